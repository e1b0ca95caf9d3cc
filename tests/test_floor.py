"""The floor as a support and "under" (docs/spec-language.md, "On the floor and under"): surface rules that
name the floor, ``anchor: floor`` and ``anchor: under`` attachments, ``within(shape, shape)``; the solver puts
such items on the floor (in the room, under the furniture), they collide with what stands on the floor, and
the independent check (app/check.py) accepts them where the spec allows it and reports them where it does
not."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import box as shapely_box

from app.check import check_snippet, format_verdict, pose_footprint
from app.export.render import scene_marks
from constraints.compiler import compile_constraints
from constraints.testing import costs, place
from dsl.errors import SpecError
from dsl.spec import load_spec, parse_spec
from snippet.model import CharacterPose, KeyframeDescription, ObjectPose, Snippet
from snippet.state import YAW, X, Y, Z
from solver.pipeline import instantiate
from solver.problem import STAGE_3D, Problem

DINING = """format: activity-snippets/spec
version: 1
venue: dining room
room: {size: [5.0, 4.0], center: table}
characters:
  footprint: {circle: 0.25}
  bands:
    - {name: legs, from: 0.0, to: 0.6, footprint: {circle: 0.14}}
    - {name: torso, from: 0.6, to: 1.45, footprint: {circle: 0.2}}
nodes:
  guest: {kind: character}
  table:
    kind: furniture
    footprint: {box: [0.8, 1.2]}
    bands: [{name: top, from: 0.7, to: 0.75}, {name: pedestal, from: 0.0, to: 0.7, footprint: {circle: 0.1}}]
    tops: {top: {height: 0.75}}
  chest: {kind: furniture, footprint: {box: [0.5, 1.0]}, bands: [{name: body, from: 0.0, to: 0.5}],
          tops: {lid: {height: 0.5}}}
  pot: {kind: furniture, footprint: {circle: 0.2}, bands: [{name: wall, from: 0.0, to: 0.3}],
        tops: {inside: {height: 0.05, footprint: {circle: 0.18}}}}
  bag: {kind: item, footprint: {box: [0.35, 0.15]}, bands: [{from: 0.0, to: 0.3}]}
  bowl: {kind: item, footprint: {circle: 0.1}, bands: [{from: 0.0, to: 0.08}]}
  crate: {kind: item, footprint: {box: [0.5, 0.5]}, bands: [{from: 0.0, to: 0.8}]}
  cup: {kind: item, footprint: {circle: 0.04}, bands: [{from: 0.0, to: 0.1}]}
edges:
  under:
    reverse: has under it
    when: u is item and u is not crate and v is table
    templates:
      - {kind: attachment, parent: v, anchor: under}
      - {name: under it, kind: position, D: 0.0, d: "within(u.footprint, v.footprint)"}
  by:
    reverse: has by it
    when: u is item and v is furniture
    templates:
      - {kind: attachment, parent: v, anchor: floor}
      - {name: beside, kind: position, D: 0.1, d: "dist(u.footprint, v.footprint)"}
  hold:
    reverse: held by
    when: u is character and v is item
    templates: [{kind: attachment, parent: u, anchor: hand}]
  near:
    reverse: has near it
    templates: [{kind: position, D: 0.5, d: "dist(u.position, v.boundary)"}]
  standing: {self: true}
rules:
  surfaces:
    - {when: u is bag, on: [floor, table, chest]}
    - {when: u is bowl, on: [floor, pot]}
    - {when: u is item, on: [table, pot]}
"""


@pytest.fixture(scope="module")
def dining():
    return parse_spec(DINING, "dining.yaml")


def problem_of(spec, nodes, edges=()):
    compiled = compile_constraints(spec, [KeyframeDescription.build(nodes, edges)])
    return compiled, Problem(compiled)


def variable(problem, instance, frame=0):
    return problem.variables[problem.var_of[frame, problem.index[instance]]]


def band_pairs(problem, a, b, frame=0):
    """The height ranges ((low, high) of a's band, of b's band) of the 3D collider pairs between two instances."""
    ia, ib = problem.index[a], problem.index[b]
    out = set()
    for part in problem.band_pairs.parts:
        for n, (k, i, j) in enumerate(zip(part.frames, part.a, part.b, strict=True)):
            if k != frame or {int(i), int(j)} != {ia, ib}:
                continue
            first = (float(part.lo_a[n, 0]), float(part.hi_a[n, 0]))
            second = (float(part.lo_b[n, 0]), float(part.hi_b[n, 0]))
            out.add((first, second) if int(i) == ia else (second, first))
    return out


def footprint(spec, snippet, node_id, k=0):
    pose = snippet.poses[k][node_id]
    category = spec.categories[snippet.keyframes[k].node(node_id).category]
    return pose_footprint(category.footprint, pose.position[0], pose.position[1], pose.orientation).polygon


# -- the spec language ---------------------------------------------------------------------------------------


def test_a_surface_rule_may_name_the_floor(dining):
    bag, bowl, cup = (dining.categories[n] for n in ("bag", "bowl", "cup"))
    assert (dining.floor_for(bag), dining.surfaces_for(bag)) == (True, ["table", "chest"])
    assert (dining.floor_for(bowl), dining.surfaces_for(bowl)) == (True, ["pot"])
    assert (dining.floor_for(cup), dining.surfaces_for(cup)) == (False, ["table", "pot"])
    reception = load_spec("specs/reception.yaml")  # its rules name no floor: its items rest on the desk
    assert not any(reception.floor_for(c) for c in reception.categories.values())


def test_the_floor_in_a_surface_rule_is_the_room_s(dining):
    with pytest.raises(SpecError) as info:
        parse_spec(DINING.replace("cup: {kind: item,", "cup: {kind: item, roles: [floor],"), "dining.yaml")
    assert info.value.message == ("rules.surfaces[0].on[0]: 'floor' here is the room's floor, and 'cup' has the "
                                  "role 'floor' too: rename that category or role")
    assert (info.value.line, info.value.column) == (DINING.splitlines().index(
        "    - {when: u is bag, on: [floor, table, chest]}") + 1, 29)
    with pytest.raises(SpecError, match=r"rules.surfaces\[1\].on\[0\]: unknown category or role 'flor'; "
                                        r"did you mean 'floor'\?"):
        parse_spec(DINING.replace("on: [floor, pot]", "on: [flor, pot]"), "dining.yaml")


@pytest.mark.parametrize("old, new, message", [
    ("u is item and u is not crate and v is table", "u is item and v is table",
     "'under' may put 'crate' (0.8 m tall) under 'table', which has 0.7 m of room under it"),
    ("u is item and u is not crate and v is table", "u is item and u is not crate and v is object",
     "'under' may connect 'bag' -> 'bag', but the parent 'bag' is not furniture (item)"),
    ("when: u is item and v is furniture", "when: v is furniture",
     "'by' may connect 'guest' -> 'table', but the child 'guest' is not an item (character)"),
])
def test_floor_and_under_attachments_are_checked(old, new, message):
    text = DINING.replace(old, new)
    with pytest.raises(SpecError) as info:
        parse_spec(text, "dining.yaml")
    assert info.value.message.split(": ", 1)[1].startswith(message), info.value.message
    assert info.value.message.split(": ", 1)[0].endswith("templates[0].anchor")


def test_within_is_zero_exactly_when_the_footprint_lies_under_on_the_floor(dining):
    """within(u.footprint, v.footprint): 0 while the bag (0.35 m deep) lies on the floor within the 0.8 m deep
    table's footprint, then 1 - exp(-overhang); on the table's top it is 0.75 m off the floor under it."""
    table = place("table")
    previous = -1.0
    for x in np.linspace(0.0, 0.5, 26):
        got = costs(dining, "under", place("bag", x, 0.2, facing=0.0), table)["under it"]
        overhang = max(x + 0.175 - 0.4, 0.0)
        assert got == pytest.approx(1 - math.exp(-overhang), abs=1e-12)
        assert (got == 0.0) == (x <= 0.225 + 1e-12)
        assert got >= previous
        previous = got
    on_top = costs(dining, "under", place("bag", 0.0, 0.2, z=0.75), table)["under it"]
    assert on_top == pytest.approx(1 - math.exp(-0.75), abs=1e-12)
    # a quarter turn: 0.35 m across, 0.15 m deep, it fits nearer the table's end
    assert costs(dining, "under", place("bag", 0.3, 0.0, facing=math.pi / 2), table)["under it"] == 0.0


# -- the solver ----------------------------------------------------------------------------------------------


def test_a_floor_item_lies_anywhere_in_the_room_wholly_inside_it(dining):
    nodes = [("table", "table"), ("bowl", "bowl"), ("crate", "crate"), ("chest", "chest"), ("pot", "pot"),
             ("bag", "bag")]
    _, problem = problem_of(dining, nodes, [("crate", "chest", "by")])
    # the crate's only place is the floor: it is placed as anything free on the floor, in metres; the bowl and
    # the bag have the floor among the tops they may rest on
    crate, bowl, bag = variable(problem, "crate"), variable(problem, "bowl"), variable(problem, "bag")
    assert crate.kind == "free" and {"x", "y", "yaw"} <= crate.params.keys()
    assert bowl.kind == bag.kind == "surface"
    assert bowl.candidates == [(problem.index["pot"], bowl.candidates[0][1]), (-1, problem.floor_row)]
    assert bag.candidates[-1] == (-1, problem.floor_row) and len(bag.candidates) == 3  # table, chest, floor
    params = problem.random_params(np.random.default_rng(3), 400, STAGE_3D)
    params[:, bowl.params["surface"]] = 1.5  # the floor
    state = problem.decode(params)[:, 0]
    room = shapely_box(-2.5, -2.0, 2.5, 2.0)
    for name, half in (("bowl", 0.1), ("crate", 0.25)):
        pose = state[:, problem.index[name]]
        assert np.all(pose[:, Z] == 0.0)
        reach = half * (np.abs(np.cos(pose[:, YAW])) + np.abs(np.sin(pose[:, YAW]))) if name == "crate" else half
        assert np.all(np.abs(pose[:, X]) <= 2.5 - reach + 1e-9) and np.all(np.abs(pose[:, Y]) <= 2.0 - reach + 1e-9)
        assert np.abs(pose[:, X]).max() > 1.5 and np.abs(pose[:, Y]).max() > 1.2  # all over the room
    crates = [pose_footprint(dining.categories["crate"].footprint, *p[[X, Y, YAW]]).polygon
              for p in state[:, problem.index["crate"]]]
    assert all(room.covers(c) for c in crates)


def test_floor_items_collide_with_what_stands_on_the_floor(dining):
    nodes = [("table", "table"), ("chest", "chest"), ("pot", "pot"), ("guest", "guest"), ("bag", "bag"),
             ("bowl", "bowl"), ("cup", "cup"), ("crate", "crate")]
    _, problem = problem_of(dining, nodes, [("crate", "chest", "by")])
    # the bag may rest on the table, the chest or the floor: on the floor it keeps clear of the pedestal, the
    # chest's body and the guest's legs; resting on a top it meets nothing of that top's owner (the bands only
    # touch), and on the chest's lid (0.5 m) it may meet the table's top (0.7 m)
    assert band_pairs(problem, "bag", "table") == {((0.0, 0.3), (0.0, 0.7)), ((0.0, 0.3), (0.7, 0.75))}
    assert band_pairs(problem, "bag", "chest") == {((0.0, 0.3), (0.0, 0.5))}
    assert ((0.0, 0.3), (0.0, 0.6)) in band_pairs(problem, "bag", "guest")
    # the bowl may lie in the pot, whose wall it meets there: that pair is exempt, as for any item in a pot
    assert band_pairs(problem, "bowl", "pot") == set()
    # a loose cup (table or pot, no floor) is exempt from both, as before
    assert band_pairs(problem, "cup", "table") == band_pairs(problem, "cup", "pot") == set()
    # a floor link's child collides with its parent
    assert band_pairs(problem, "crate", "chest") == {((0.0, 0.8), (0.0, 0.5))}


def test_under_keeps_the_item_on_the_floor_within_the_footprint(dining):
    _, problem = problem_of(dining, [("table", "table"), ("bag", "bag")], [("bag", "table", "under")])
    bag = variable(problem, "bag")
    assert bag.kind == "surface" and bag.candidates == [(problem.index["table"], bag.candidates[0][1])]
    assert problem.on_floor(bag.candidates[0][1])
    assert band_pairs(problem, "bag", "table") == {((0.0, 0.3), (0.0, 0.7))}  # the pedestal, not the top
    state = problem.decode(problem.random_params(np.random.default_rng(0), 200, STAGE_3D))[:, 0]
    top = shapely_box(-0.4, -0.6, 0.4, 0.6)
    for pose in state[:, problem.index["bag"]]:
        assert pose[Z] == 0.0
        assert top.covers(pose_footprint(dining.categories["bag"].footprint, pose[X], pose[Y], pose[YAW]).polygon)
    assert problem.supports(np.zeros(problem.dim)) == [{}]  # it rests on the floor, not on the table


@pytest.mark.parametrize("seed", range(3))
def test_solved_floor_and_under_items_pass_the_check(dining, seed):
    nodes = [("table", "table"), ("chest", "chest"), ("guest", "guest"), ("bag", "bag"), ("bowl", "bowl"),
             ("crate", "crate"), ("cup", "cup")]
    edges = [("bag", "table", "under"), ("crate", "chest", "by"), ("guest", "table", "near"),
             ("guest", "guest", "standing")]
    compiled = compile_constraints(dining, [KeyframeDescription.build(nodes, edges)])
    result = instantiate(compiled, seed=seed)
    verdict = check_snippet(result.snippet, dining, walks=False)
    assert verdict.passed, format_verdict(verdict)
    poses = result.snippet.poses[0]
    assert poses["bag"].position[2] == poses["crate"].position[2] == poses["bowl"].position[2] == 0.0
    assert shapely_box(-0.4, -0.6, 0.4, 0.6).covers(footprint(dining, result.snippet, "bag"))
    assert footprint(dining, result.snippet, "crate").distance(footprint(dining, result.snippet, "chest")) <= 0.11
    assert result.satisfied == result.total


# -- the independent check -----------------------------------------------------------------------------------


def test_check_a_loose_item_on_the_floor_where_the_spec_allows_it(dining):
    nodes = [("table", "table"), ("chest", "chest"), ("guest", "guest"), ("bag", "bag"), ("cup", "cup")]
    frame = KeyframeDescription.build(nodes, [("guest", "guest", "standing")])

    def verdict(bag, cup=(0.0, 0.3, 0.75)):
        poses = {"table": ObjectPose((0.0, 0.0, 0.0), 0.0), "chest": ObjectPose((1.5, 0.0, 0.0), 0.0),
                 "guest": CharacterPose((0.0, 1.2, 0.0), -math.pi / 2), "bag": ObjectPose(bag, 0.0),
                 "cup": ObjectPose(cup, 0.0)}
        return check_snippet(Snippet("test", "dining room", (frame,), (poses,)), dining)

    assert verdict((0.5, 1.0, 0.0)).passed  # on the floor by the guest: the bag's rule names the floor
    assert verdict((0.0, -0.3, 0.75)).passed  # on the table's top
    assert verdict((1.5, 0.3, 0.5)).passed  # on the chest's lid
    # a cup on the floor: its rule names the table and the pot only
    failure = verdict((0.5, 1.0, 0.0), cup=(-1.0, -1.0, 0.0)).failures
    assert [(f.kind, f.instances, f.depth) for f in failure] == [("unsupported", ("cup",), pytest.approx(0.75))]
    assert failure[0].detail == ("on the floor, though a loose cup rests on table in this venue "
                                 "(rules.surfaces does not name the floor for it)")
    # the bag on the floor in the chest's body: on the floor it is exempt from nothing
    failure = verdict((1.5, 0.3, 0.0)).failures
    assert [(f.kind, f.instances) for f in failure] == [("collision", ("bag", "chest"))]
    # the reception names no floor: a bag on its floor is unsupported, as it always was
    reception = load_spec("specs/reception.yaml")
    frame = KeyframeDescription.build([("desk", "desk"), ("bag", "bag")], [])
    poses = {"desk": ObjectPose((0.0, 0.0, 0.0), 0.0), "bag": ObjectPose((1.0, 0.5, 0.0), 0.0)}
    failure = check_snippet(Snippet("test", "reception", (frame,), (poses,)), reception).failures
    assert [(f.kind, f.instances) for f in failure] == [("unsupported", ("bag",))]


def test_check_an_item_under_furniture(dining):
    nodes = [("table", "table"), ("bag", "bag")]
    frame = KeyframeDescription.build(nodes, [("bag", "table", "under")])

    def verdict(x, y, z=0.0, yaw=0.0):
        poses = {"table": ObjectPose((0.0, 0.0, 0.0), 0.0), "bag": ObjectPose((x, y, z), yaw)}
        return check_snippet(Snippet("test", "dining room", (frame,), (poses,)), dining)

    assert verdict(0.1, 0.35).passed  # under the top, clear of the pedestal (0.1 m), within the footprint
    failure = verdict(0.3, 0.35).failures
    assert [(f.kind, f.instances) for f in failure] == [("overhang", ("bag", "table"))]
    assert failure[0].depth == pytest.approx(0.075)  # 0.3 + 0.175 - 0.4
    assert failure[0].detail == "it reaches 0.075 m beyond the footprint of table, which it lies under (under)"
    failure = verdict(0.1, 0.35, z=0.2).failures
    assert [(f.kind, f.depth) for f in failure] == [("unsupported", pytest.approx(0.2))]
    assert failure[0].detail.startswith("its base is at z = 0.200 m, the floor at 0.000 m (0.200 m above it)")
    # on the pedestal: under its parent, an item is not exempt from it
    failure = verdict(0.0, 0.0, yaw=math.pi / 2).failures
    assert [(f.kind, f.instances) for f in failure] == [("collision", ("bag", "table"))]
    assert "into pedestal of table" in failure[0].detail


def test_check_an_item_on_the_floor_by_an_edge(dining):
    frame = KeyframeDescription.build([("table", "table"), ("chest", "chest"), ("crate", "crate"),
                                       ("guest", "guest")], [("crate", "chest", "by"), ("guest", "crate", "hold")])

    def failures(crate):
        poses = {"table": ObjectPose((0.0, 0.0, 0.0), 0.0), "chest": ObjectPose((1.5, 0.0, 0.0), 0.0),
                 "crate": ObjectPose(crate, 0.0), "guest": CharacterPose((-1.5, 1.0, 0.0), 0.0)}
        return check_snippet(Snippet("test", "dining room", (frame,), (poses,)), dining).failures

    # held and on the floor: the description rule 'held, or on or in one thing' counts floor links
    assert [f.detail.split(":")[0] for f in failures((1.5, 0.8, 0.0)) if f.kind == "description"] == [
        "held, or on or in one thing"]
    frame = KeyframeDescription.build(frame.nodes, [("crate", "chest", "by")])
    assert failures((1.5, 0.8, 0.0)) == ()  # beside the chest, on the floor
    assert [(f.kind, f.depth) for f in failures((1.5, 0.8, 0.05))] == [("unsupported", pytest.approx(0.05))]
    assert [(f.kind, f.instances) for f in failures((1.5, 0.6, 0.0))] == [("collision", ("chest", "crate"))]
    assert [(f.kind, f.instances) for f in failures((2.4, 0.8, 0.0))][:1] == [("out-of-room", ("crate",))]


def test_a_floor_item_shows_in_the_pictures(dining):
    """The top-down view draws an item under a table over the table's footprint, at its own place."""
    categories = {"table": dining.categories["table"], "bag": dining.categories["bag"]}
    poses = {"table": np.array([0.0, 0.0, 0.0, 0.0, 0.0]), "bag": np.array([0.1, 0.35, 0.0, 0.0, 0.0])}
    marks = scene_marks(categories, poses, {"bag": ("table", "under")})
    outlines = [m for m in marks if m.kind == "polygon"]
    table = next(m for m in outlines if max(abs(x) for x, _ in m.points) == pytest.approx(0.4))
    bag = next(m for m in outlines if m is not table)
    np.testing.assert_allclose(sorted(bag.points), [(-0.075, 0.275), (-0.075, 0.425), (0.275, 0.275), (0.275, 0.425)])
    assert bag.zorder > table.zorder


def test_a_floor_item_stands_on_the_floor_in_the_gltf_file(dining):
    """The 3D export (and the viewer, which loads the same poses) puts an item under a table at its place on the
    floor (y-up: height 0), beneath the table's top."""
    pygltflib = pytest.importorskip("pygltflib")
    from app.export import gltf

    frame = KeyframeDescription.build([("table", "table"), ("bag", "bag")], [("bag", "table", "under")])
    poses = {"table": ObjectPose((0.0, 0.0, 0.0), 0.0), "bag": ObjectPose((0.1, 0.35, 0.0), 0.0)}
    document = pygltflib.GLTF2.load_from_bytes(gltf.export_glb(Snippet("t", "dining room", (frame,), (poses,)), dining))
    bag = next(n for n in document.nodes if n.name == "bag")
    np.testing.assert_allclose(bag.translation, [0.1, 0.0, -0.35], atol=1e-6)
