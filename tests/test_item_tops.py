"""Tops on items, which top an attachment means, and a top's capacity (docs/spec-language.md, "Top surfaces",
"Attachment templates", "Surface rules", "On an item's top: a tray, a plate"): the language and its errors, the
costs through constraints.testing, the solver (a tray's glasses apart, on the tray, where the tray goes; food that
may lie on a plate or beside it), the animation (glasses ride on a tray that comes and goes), the pictures, and the
independent check (app/check.py: on the item's top, at its height, not over its edge, apart, within capacity)."""

from __future__ import annotations

import json
import math
from itertools import combinations

import numpy as np
import pytest
from shapely.geometry import box as shapely_box

from app.animation import animate
from app.check import check_snippet, format_verdict, pose_footprint
from app.cli import main
from app.export.render import scene_marks
from constraints.compiler import check_descriptions, compile_constraints
from constraints.errors import CompileError
from constraints.testing import costs, place
from dsl.descriptions import attachments, violations
from dsl.errors import SpecError
from dsl.spec import load_spec, parse_spec
from snippet.io import write_snippet
from snippet.model import CharacterPose, ObjectPose, Snippet
from snippet.model import KeyframeDescription as G
from snippet.state import YAW, X, Y, Z
from solver.pipeline import instantiate
from solver.problem import STAGE_3D, Problem

HALL = """format: activity-snippets/spec
version: 1
venue: hall
room: {size: [5.0, 4.0], center: table}
characters:
  footprint: {circle: 0.25}
  bands:
    - {name: legs, from: 0.0, to: 0.6, footprint: {circle: 0.14}}
    - {name: torso, from: 0.6, to: 1.45, footprint: {circle: 0.2}}
  hands: [{height: 1.0, offset: [0.3, -0.15]}, {height: 1.0, offset: [0.3, 0.15]}]
nodes:
  waiter: {kind: character}
  table:
    kind: furniture
    roles: [surface]
    footprint: {box: [0.8, 1.2]}
    bands: [{name: top, from: 0.7, to: 0.75}, {name: legs, from: 0.0, to: 0.7, footprint: {circle: 0.06}}]
    tops: {top: {height: 0.75}}
  cabinet:
    kind: furniture
    footprint: {box: [0.4, 0.8]}
    bands: [{name: body, from: 0.0, to: 0.05}, {name: lid, from: 0.85, to: 0.9}]
    tops: {top: {height: 0.9}, shelf: {height: 0.45, footprint: {box: [0.36, 0.76]}}}
  tray:
    kind: item
    footprint: {box: [0.36, 0.5]}
    bands: [{from: 0.0, to: 0.02}]
    tops: {top: {height: 0.02, capacity: 3}}
  plate:
    kind: item
    footprint: {circle: 0.13}
    bands: [{from: 0.0, to: 0.03}]
    tops: {top: {height: 0.02, footprint: {circle: 0.11}, capacity: 1}}
  board:
    kind: item
    footprint: {box: [0.3, 0.45]}
    bands: [{from: 0.0, to: 0.02}]
    tops: {top: {height: 0.02}}
  glass: {kind: item, footprint: {circle: 0.04}, bands: [{from: 0.0, to: 0.15}]}
  food: {kind: item, footprint: {circle: 0.1}, bands: [{from: 0.0, to: 0.08}]}
  cup: {kind: item, footprint: {circle: 0.04}, bands: [{from: 0.0, to: 0.1}]}
edges:
  hold:
    reverse: held by
    when: u is character and v is item
    templates: [{kind: attachment, parent: u, anchor: hand}]
  on:
    reverse: has on it
    when: u is glass and v is tray or u is item and v is plate
    templates:
      - {kind: attachment, parent: v, anchor: top, top: top}
      - {name: on it, kind: position, D: 0.0, d: "overhang(u.footprint, v.top(top))"}
  set on:
    reverse: has set on it
    when: u is glass and v is board
    templates:
      - {kind: attachment, parent: v, anchor: top}        # not free: on an item it still slides
  above:
    reverse: below
    when: u is item and v is surface
    templates:
      - {kind: attachment, parent: v, anchor: top, free: true}
      - {name: on the top, kind: position, D: 0.0, d: "overhang(u.footprint, v.top)"}
  shelved:
    reverse: shelves
    when: u is cup and v is cabinet
    templates:
      - {kind: attachment, parent: v, anchor: top, top: shelf, free: true}
  near:
    reverse: has near it
    templates: [{kind: position, D: 0.4, d: "dist(u.position, nearest(v.boundary, u.position))"}]
  standing: {self: true}
rules:
  surfaces:
    - {when: u is food, on: [plate, table]}
    - {when: u is tray, on: [table, tray]}
    - {when: u is item, on: [table]}
"""

GLASSES = [(f"glass-{i}", "glass") for i in (1, 2, 3)]
ON_TRAY = [(g, "tray", "on") for g, _ in GLASSES]


@pytest.fixture(scope="module")
def hall():
    return parse_spec(HALL, "hall.yaml")


def error_of(text: str) -> SpecError:
    with pytest.raises(SpecError) as info:
        parse_spec(text, "hall.yaml")
    return info.value


def place_of(text: str, needle: str) -> tuple[int, int]:
    index = text.index(needle)
    return text.count("\n", 0, index) + 1, index - (text.rfind("\n", 0, index) + 1) + 1


def outline(spec, snippet, node_id, k=0):
    pose = snippet.poses[k][node_id]
    category = spec.categories[snippet.keyframes[k].node(node_id).category]
    return pose_footprint(category.footprint, pose.position[0], pose.position[1], pose.orientation).polygon


def top_outline(spec, snippet, node_id, top="top", k=0):
    pose = snippet.poses[k][node_id]
    category = spec.categories[snippet.keyframes[k].node(node_id).category]
    return pose_footprint(category.tops[top].footprint, pose.position[0], pose.position[1], pose.orientation).polygon


# -- the spec language ---------------------------------------------------------------------------------------


def test_items_have_tops_with_a_capacity(hall):
    tray, plate = hall.categories["tray"].tops["top"], hall.categories["plate"].tops["top"]
    assert (tray.height, tray.capacity, plate.capacity, hall.categories["table"].tops["top"].capacity) == (
        0.02, 3, 1, None)
    assert hall.categories["plate"].height == 0.03  # its rim band: the top does not raise it
    for bad in ("0", "1.5"):
        text = HALL.replace("capacity: 3}", f"capacity: {bad}}}")
        error = error_of(text)
        assert error.message.startswith("nodes.tray.tops.top.capacity: "), error.message
        assert (error.line, error.column) == place_of(text, f"{bad}}}}}")


def test_the_named_top_and_its_errors(hall):
    assert [t.top for t in hall.edges["on"].templates] == ["top", None]
    assert hall.edges["shelved"].templates[0].top == "shelf"
    error = error_of(HALL.replace("top: shelf, free: true", "top: shelve, free: true"))
    assert error.message == ("edges.shelved.templates[0].top: unknown top 'shelve': no parent this template may "
                             "attach to has one; did you mean 'shelf'?")
    assert (error.line, error.column) == place_of(HALL, "shelf, free: true")
    error = error_of(HALL.replace("when: u is cup and v is cabinet", "when: u is cup and v is furniture"))
    assert error.message == ("edges.shelved.templates[0].top: 'shelved' may connect 'cup' -> 'table', but the parent "
                             "'table' has no top 'shelf' (its tops: top); narrow the edge's or the template's 'when', "
                             "or give 'table' a top 'shelf'")
    assert (error.line, error.column) == place_of(HALL, "shelf, free: true")
    error = error_of(HALL.replace("[{kind: attachment, parent: u, anchor: hand}]",
                                  "[{kind: attachment, parent: u, anchor: hand, top: top}]"))
    assert error.message == ("edges.hold.templates[0].top: 'top' names which of the parent's tops the child goes on: "
                             "it goes with anchor: top, not anchor: hand")
    error = error_of(HALL.replace('d: "overhang(u.footprint, v.top(top))"}',
                                  'd: "overhang(u.footprint, v.top(top))", top: top}'))
    assert error.message == "edges.on.templates[1].top: a position template takes no 'top'"


def test_surface_rules_may_name_items_and_tops(hall):
    food, tray, cup = (hall.categories[n] for n in ("food", "tray", "cup"))
    assert hall.surfaces_for(food) == ["table", "plate"]
    assert hall.surfaces_for(tray) == ["table", "tray"]  # stacked trays: never one on what rests on it (below)
    assert hall.surfaces_for(cup) == ["table"]  # without a rule naming it, an item is no surface
    text = HALL.replace("- {when: u is item, on: [table]}", "- {when: u is cup, on: [cabinet], tops: [shelf]}\n"
                        "    - {when: u is item, on: [table]}")
    shelved = parse_spec(text, "hall.yaml")
    assert shelved.surfaces_for(shelved.categories["cup"]) == ["cabinet"]
    assert shelved.tops_for(shelved.categories["cup"], shelved.categories["cabinet"]) == ["shelf"]
    error = error_of(text.replace("tops: [shelf]", "tops: [shelve]"))
    assert error.message == ("rules.surfaces[2].tops[0]: unknown top 'shelve': nothing the rule's 'on' names has one; "
                             "did you mean 'shelf'?")
    assert (error.line, error.column) == place_of(text.replace("tops: [shelf]", "tops: [shelve]"), "shelve]")
    error = error_of(text.replace("on: [cabinet], tops", "on: [cabinet, table], tops"))
    assert error.message == ("rules.surfaces[2].tops: 'table' (named by 'table' in 'on') has none of the tops shelf "
                             "(its tops: top); name its tops here, or leave it out of 'on'")
    error = error_of(HALL.replace("on: [plate, table]", "on: [glass, table]"))
    assert error.message == "rules.surfaces[0].on[0]: no 'glass' has a top surface"


# -- what a description may say: capacity ---------------------------------------------------------------------


def crowded_tray(n=4):
    glasses = [(f"glass-{i}", "glass") for i in range(1, n + 1)]
    return G.build([("table", "table"), ("tray", "tray"), *glasses],
                   [("tray", "table", "above"), *[(g, "tray", "on") for g, _ in glasses]])


def test_a_fourth_glass_on_a_tray_for_three_is_refused(hall):
    frames = [crowded_tray(3), crowded_tray(4)]
    compile_constraints(hall, frames)  # the constraints compile; the description is what is wrong
    with pytest.raises(CompileError) as info:
        check_descriptions(hall, frames)
    assert str(info.value) == ("$.keyframes[1]: keyframe 2: 'tray' (tray) has 4 items on its top 'top' (glass-1, "
                               "glass-2, glass-3, glass-4), more than its capacity of 3")
    broken = violations(hall, frames[1], attachments(hall, frames, 1), 1)
    assert [(v.node, v.top, v.count, v.rule.name) for v in broken] == [("tray", "top", 4, "capacity")]
    assert violations(hall, frames[0], attachments(hall, frames, 0), 0) == []


def test_a_free_child_on_a_parent_with_several_tops_counts_where_it_lies():
    """A top's capacity counts the links that mean it; a free child of a parent with several tops is on none of
    them until it is placed (the desk's upper and lower tops)."""
    text = HALL.replace("tops: {top: {height: 0.9}, shelf:", "tops: {top: {height: 0.9, capacity: 1}, shelf:")
    spec = parse_spec(text.replace("when: u is item and v is surface", "when: u is item and v is cabinet"), "h.yaml")
    frame = G.build([("cabinet", "cabinet"), ("a", "glass"), ("b", "glass")],
                    [("a", "cabinet", "above"), ("b", "cabinet", "above")])
    assert [link.top for link in attachments(spec, [frame], 0)] == [None, None]
    check_descriptions(spec, [frame])


def test_compile_lists_the_capacities_and_the_rules_tops(tmp_path, capsys):
    spec_path = tmp_path / "hall.yaml"
    spec_path.write_text(HALL.replace("- {when: u is item, on: [table]}", "- {when: u is cup, on: [cabinet], tops: "
                                      "[shelf]}\n    - {when: u is item, on: [table]}"), encoding="utf-8")
    assert main(["compile", str(spec_path)]) == 0
    out = capsys.readouterr().out
    assert "  surface: on cabinet (their tops shelf) when u is cup" in out
    assert "parent v, anchor top, its top 'shelf', free on the surface" in out
    assert main(["compile", str(spec_path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {row["category"]: row.get("capacity") for row in data["categories"] if row["tops"]} == {
        "table": None, "cabinet": None, "tray": {"top": 3}, "plate": {"top": 1}, "board": None}
    assert data["rules"]["surfaces"][2] == {"when": "u is cup", "on": ["cabinet"], "tops": ["shelf"]}


def test_compile_keyframes_reports_the_capacity(tmp_path, capsys):
    spec_path = tmp_path / "hall.yaml"
    spec_path.write_text(HALL, encoding="utf-8")
    keyframes = tmp_path / "k.json"
    write_snippet(Snippet("serve", "hall", (crowded_tray(4),)), keyframes)
    assert main(["compile", str(spec_path), "--keyframes", str(keyframes)]) == 2
    err = capsys.readouterr().err
    assert "keyframe 1: 'tray' (tray) has 4 items on its top 'top'" in err and "more than its capacity of 3" in err
    assert "Traceback" not in err


# -- the costs -------------------------------------------------------------------------------------------------


def test_on_a_tray_is_met_exactly_while_the_whole_foot_is_on_it(hall):
    tray = place("tray", 1.0, 0.5, z=0.75, facing=math.pi / 2)  # 0.5 m along x, 0.36 m along y
    previous = -1.0
    for dx in np.linspace(0.0, 0.4, 21):
        got = costs(hall, "on", place("glass", 1.0 + dx, 0.5, z=0.77), tray)["on it"]
        beyond = max(dx + 0.04 - 0.25, 0.0)
        assert got == pytest.approx(1 - math.exp(-beyond), abs=1e-9)
        assert got >= previous
        previous = got
    restaurant = "specs/restaurant.yaml"
    plate = place("plate", 0.2, 0.3, z=0.75)
    assert costs(restaurant, "above", place("food", 0.2, 0.3, z=0.77), plate)["position"] == 0.0
    assert costs(restaurant, "above", place("food", 0.27, 0.3, z=0.77), plate)["position"] == pytest.approx(
        1 - math.exp(-0.06), abs=1e-9)  # 7 cm off the 11 cm well: 6 cm over the rim


# -- the solver ----------------------------------------------------------------------------------------------


def carried_then_set_down():
    everyone = [("table", "table"), ("sam", "waiter"), ("tray", "tray"), *GLASSES]
    return [G.build(everyone, [("sam", "tray", "hold"), ("sam", "table", "near"), *ON_TRAY]),
            G.build(everyone, [("tray", "table", "above"), ("sam", "table", "near"), *ON_TRAY])]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_three_glasses_on_a_tray_stand_apart_on_it_and_follow_it(hall, seed):
    result = instantiate(compile_constraints(hall, carried_then_set_down()), seed=seed)
    snippet = result.snippet
    assert result.satisfied == result.total
    for k in (0, 1):
        tray = snippet.poses[k]["tray"]
        top = top_outline(hall, snippet, "tray", k=k)
        for glass, _ in GLASSES:
            assert snippet.poses[k][glass].position[2] == pytest.approx(tray.position[2] + 0.02, abs=1e-9)
            assert top.buffer(1e-9).covers(outline(hall, snippet, glass, k))
        for a, b in combinations([g for g, _ in GLASSES], 2):
            assert outline(hall, snippet, a, k).distance(outline(hall, snippet, b, k)) >= 0.0
            assert math.dist(snippet.poses[k][a].position[:2], snippet.poses[k][b].position[:2]) >= 0.08 - 0.01
    held = snippet.poses[0]["tray"].position[2]
    assert held == pytest.approx(1.0) and snippet.poses[1]["tray"].position[2] == pytest.approx(0.75)
    # the glasses keep their places on the tray from the waiter's hand to the table: they move with it
    for glass, _ in GLASSES:
        local = []
        for k in (0, 1):
            tray, pose = snippet.poses[k]["tray"], snippet.poses[k][glass]
            dx, dy = pose.position[0] - tray.position[0], pose.position[1] - tray.position[1]
            c, s = math.cos(tray.orientation), math.sin(tray.orientation)
            local.append((c * dx + s * dy, -s * dx + c * dy))
        assert local[0] == pytest.approx(local[1], abs=1e-9)
    assert check_snippet(snippet, hall).passed, format_verdict(check_snippet(snippet, hall))


def test_a_tray_s_glasses_lie_on_it_in_any_state(hall):
    """400 random decodings: every glass within the tray's top box and at its height, wherever the waiter holds it."""
    compiled = compile_constraints(hall, carried_then_set_down()[:1])
    problem = Problem(compiled)
    glass = problem.variables[problem.var_of[0, problem.index["glass-1"]]]
    assert glass.kind == "surface" and [p for p, _ in glass.candidates] == [problem.index["tray"]]
    state = problem.decode(problem.random_params(np.random.default_rng(5), 400, STAGE_3D))[:, 0]
    tray = state[:, problem.index["tray"]]
    for g, _ in GLASSES:
        pose = state[:, problem.index[g]]
        dx, dy = pose[:, X] - tray[:, X], pose[:, Y] - tray[:, Y]
        c, s = np.cos(tray[:, YAW]), np.sin(tray[:, YAW])
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        assert np.all(np.abs(lx) <= 0.18 - 0.04 + 1e-9) and np.all(np.abs(ly) <= 0.25 - 0.04 + 1e-9)
        assert np.allclose(pose[:, Z], tray[:, Z] + 0.02)
        assert np.abs(lx).max() > 0.1 and np.abs(ly).max() > 0.15  # all over the tray
    # the glasses collide with one another on it (no top of it shares)
    pairs = {(int(i), int(j)) for part in problem.band_pairs.parts for i, j in zip(part.a, part.b, strict=True)}
    ids = [problem.index[g] for g, _ in GLASSES]
    assert all((a, b) in pairs or (b, a) in pairs for a, b in combinations(ids, 2))


def test_on_an_item_s_top_a_child_slides_free_or_not(hall):
    """'set on' has no free: true, but three glasses on a board do not stand at one point."""
    frame = G.build([("table", "table"), ("board", "board"), *GLASSES],
                    [("board", "table", "above"), *[(g, "board", "set on") for g, _ in GLASSES]])
    snippet = instantiate(compile_constraints(hall, [frame]), seed=0).snippet
    points = [snippet.poses[0][g].position for g, _ in GLASSES]
    assert min(math.dist(a[:2], b[:2]) for a, b in combinations(points, 2)) >= 0.07
    assert check_snippet(snippet, hall).passed


def test_a_named_top_is_the_one_the_child_goes_on(hall):
    frame = G.build([("table", "table"), ("cabinet", "cabinet"), ("cup", "cup")], [("cup", "cabinet", "shelved")])
    snippet = instantiate(compile_constraints(hall, [frame]), seed=0).snippet
    assert snippet.poses[0]["cup"].position[2] == pytest.approx(snippet.poses[0]["cabinet"].position[2] + 0.45)
    assert top_outline(hall, snippet, "cabinet", "shelf").covers(outline(hall, snippet, "cup"))
    assert check_snippet(snippet, hall).passed


def test_loose_food_may_lie_on_a_plate_within_its_capacity(hall):
    frame = G.build([("table", "table"), ("plate", "plate"), ("bread", "food"), ("soup", "food")],
                    [("plate", "table", "above")])
    problem = Problem(compile_constraints(hall, [frame]))
    names = problem.compiled.instances
    candidates = {names[v.instance]: sorted(names[p] for p, _ in v.candidates)
                  for v in problem.variables if v.kind == "surface"}
    # one serving fits the plate: the first loose food (in instance order) is offered it, the second only the table
    assert candidates == {"plate": ["table"], "bread": ["plate", "table"], "soup": ["table"]}
    # bread beside the plate on the table collides with it; on the plate's top it does not
    params = problem.random_params(np.random.default_rng(0), 2, STAGE_3D)
    bread = problem.variables[problem.var_of[0, problem.index["bread"]]]
    plate = problem.variables[problem.var_of[0, problem.index["plate"]]]
    params[:, plate.params["sx"]] = params[:, plate.params["sy"]] = 0.0
    params[:, bread.params["sx"]] = params[:, bread.params["sy"]] = 0.0
    params[:, bread.params["surface"]] = [0.5, 1.5]  # candidates in instance order: the table, then the plate
    state = problem.decode(params)
    assert state[:, 0, problem.index["bread"], Z].tolist() == pytest.approx([0.75, 0.77])
    depth = problem.collision_depth(state, STAGE_3D).max(axis=1)
    assert depth[0] > 0.2 and depth[1] == 0.0
    for seed in range(3):
        snippet = instantiate(problem.compiled, seed=seed).snippet
        assert check_snippet(snippet, hall).passed, format_verdict(check_snippet(snippet, hall))


def test_items_never_rest_on_what_rests_on_them(hall):
    """Trays may lie on trays: each is offered only the trays that do not lie on it, in instance order."""
    frame = G.build([("table", "table"), ("t1", "tray"), ("t2", "tray"), ("t3", "tray")], [])
    problem = Problem(compile_constraints(hall, [frame]))
    names = problem.compiled.instances
    offered = {names[v.instance]: sorted(names[p] for p, _ in v.candidates) for v in problem.variables
               if v.kind == "surface"}
    assert offered == {"t1": ["t2", "t3", "table"], "t2": ["t3", "table"], "t3": ["table"]}
    snippet = instantiate(problem.compiled, seed=1).snippet
    assert check_snippet(snippet, hall).passed


# -- the animation and the pictures -------------------------------------------------------------------------


def test_glasses_ride_on_a_tray_that_comes_and_goes(hall):
    everyone = [("table", "table"), ("sam", "waiter"), ("tray", "tray"), *GLASSES]
    empty = G.build([("table", "table")], [])
    frames = [empty, G.build(everyone, [("sam", "tray", "hold"), ("sam", "table", "near"), *ON_TRAY]),
              G.build(everyone, [("tray", "table", "above"), ("sam", "table", "near"), *ON_TRAY]), empty]
    snippet = instantiate(compile_constraints(hall, frames), seed=0).snippet
    motion = animate(snippet, hall)
    tray = motion.tracks["tray"]
    assert tray.visible[1:-1].sum() > tray.visible[motion.keyframe_frames].sum()  # seen on the way in and out
    for glass, _ in GLASSES:
        track = motion.tracks[glass]
        assert (track.visible == tray.visible).all()
        shown = np.flatnonzero(track.visible)
        offset = track.positions[shown] - tray.positions[shown]
        assert np.allclose(offset[:, 2], 0.02)
        assert np.allclose(np.hypot(offset[:, 0], offset[:, 1]), np.hypot(*offset[0, :2]))
    assert check_snippet(snippet, hall, motion).passed


def test_loose_food_on_a_plate_goes_where_the_plate_goes(hall):
    """No edge puts the food on the plate: the animation finds it there (not on the table 2 cm below) and carries
    it with the plate from the table to the waiter's hand."""
    nodes = [("table", "table"), ("sam", "waiter"), ("plate", "plate"), ("soup", "food")]
    frames = (G.build(nodes, [("plate", "table", "above")]), G.build(nodes, [("sam", "plate", "hold")]))
    poses = ({"table": ObjectPose((0.0, 0.0, 0.0), 0.0), "sam": CharacterPose((-0.8, 0.0, 0.0), 0.0),
              "plate": ObjectPose((-0.2, 0.1, 0.75), 0.0), "soup": ObjectPose((-0.2, 0.1, 0.77), 0.0)},
             {"table": ObjectPose((0.0, 0.0, 0.0), 0.0), "sam": CharacterPose((-0.8, 0.0, 0.0), 0.0),
              "plate": ObjectPose((-0.5, -0.15, 1.0), 0.0), "soup": ObjectPose((-0.5, -0.15, 1.02), 0.0)})
    snippet = Snippet("serve", "hall", frames, poses)
    motion = animate(snippet, hall)
    soup, plate = motion.tracks["soup"], motion.tracks["plate"]
    assert soup.parent[0] == soup.parent[-1] == "plate"
    assert np.allclose(soup.positions - plate.positions, [0.0, 0.0, 0.02])
    assert plate.positions[:, 2].min() < 0.76 and plate.positions[:, 2].max() > 0.99  # it was lifted
    assert check_snippet(snippet, hall, motion).passed, format_verdict(check_snippet(snippet, hall, motion))


def test_the_picture_draws_a_glass_over_the_tray_it_lies_on(hall):
    categories = {"sam": hall.categories["waiter"], "tray": hall.categories["tray"],
                  "glass-1": hall.categories["glass"]}
    poses = {"sam": np.array([0.0, 0.0, 0.0, 0.0, 0.0]), "tray": np.array([0.3, -0.15, 1.0, 0.0, 0.0]),
             "glass-1": np.array([0.4, -0.15, 1.02, 0.0, 0.0])}
    marks = scene_marks(categories, poses, {"tray": ("sam", "hand"), "glass-1": ("tray", "top")})
    layer = {m.points[0]: m.zorder for m in marks if m.kind in ("circle", "polygon") and m.fill}
    assert layer[(0.4, -0.15)] > max(z for p, z in layer.items() if p != (0.4, -0.15) and z < 6.2)


# -- the independent check ------------------------------------------------------------------------------------


def plated(food_at, food_z=0.77):
    frame = G.build([("table", "table"), ("plate", "plate"), ("soup", "food")],
                    [("plate", "table", "above"), ("soup", "plate", "on")])
    poses = {"table": ObjectPose((0.0, 0.0, 0.0), 0.0), "plate": ObjectPose((0.2, 0.3, 0.75), 0.0),
             "soup": ObjectPose((*food_at, food_z), 0.0)}
    return Snippet("serve", "hall", (frame,), (poses,))


def test_the_check_holds_food_to_its_plate_s_top(hall):
    assert check_snippet(plated((0.2, 0.3)), hall).passed
    verdict = check_snippet(plated((0.27, 0.3)), hall)
    assert format_verdict(verdict).splitlines()[1:] == [
        "  keyframe 1  overhang 6.0 cm  soup / plate: it reaches 0.060 m beyond the edge of the top of plate (on)"]
    verdict = check_snippet(plated((0.2, 0.3), food_z=0.80), hall)
    assert [(f.kind, f.instances, round(f.depth, 3)) for f in verdict.failures] == [
        ("unsupported", ("soup", "plate"), 0.03)]
    assert "its base is at z = 0.800 m, the top of plate at 0.770 m" in verdict.failures[0].detail


def test_a_glass_hanging_off_a_plate_is_caught_by_snippet_check(tmp_path, capsys):
    """A glass on a plate's rim: its centre on the plate's 11 cm well, 3 cm of its foot over the edge."""
    frame = G.build([("table", "table"), ("plate", "plate"), ("glass", "glass")],
                    [("plate", "table", "above"), ("glass", "plate", "on")])
    poses = {"table": ObjectPose((0.0, 0.0, 0.0), 0.0), "plate": ObjectPose((-0.1, 0.0, 0.75), 0.0),
             "glass": ObjectPose((-0.1, 0.1, 0.77), 0.0)}
    spec_path, path = tmp_path / "hall.yaml", tmp_path / "snippet.json"
    spec_path.write_text(HALL, encoding="utf-8")
    write_snippet(Snippet("serve", "hall", (frame,), (poses,)), path)
    assert main(["check", str(path), "--spec", str(spec_path)]) == 1
    out = capsys.readouterr().out
    assert out.splitlines()[0].endswith("snippet.json: plausibility: 1 failure in 1 keyframe (overhang 1)")
    assert out.splitlines()[1] == (
        "  keyframe 1  overhang 3.0 cm  glass / plate: it reaches 0.030 m beyond the edge of the top of plate (on)")
    poses["glass"] = ObjectPose((-0.1, 0.0, 0.77), 0.0)
    write_snippet(Snippet("serve", "hall", (frame,), (poses,)), path)
    assert main(["check", str(path), "--spec", str(spec_path)]) == 0


def test_the_check_holds_the_restaurant_s_food_to_its_plate():
    restaurant = load_spec("specs/restaurant.yaml")
    frame = G.build([("table", "table"), ("plate", "plate"), ("soup", "food")],
                    [("plate", "table", "above"), ("soup", "plate", "above")])
    poses = {"table": ObjectPose((0.0, 0.0, 0.0), 0.0), "plate": ObjectPose((-0.1, 0.0, 0.75), 0.0),
             "soup": ObjectPose((-0.1, 0.09, 0.77), 0.0)}
    verdict = check_snippet(Snippet("serve food", "restaurant", (frame,), (poses,)), restaurant)
    assert [(f.kind, f.instances, round(f.depth, 3)) for f in verdict.failures] == [
        ("overhang", ("soup", "plate"), 0.08)]


def test_the_check_counts_a_top_s_capacity_with_loose_items(hall):
    frame = G.build([("table", "table"), ("plate", "plate"), ("bread", "food"), ("soup", "food")],
                    [("plate", "table", "above"), ("bread", "plate", "on")])
    poses = {"table": ObjectPose((0.0, 0.0, 0.0), 0.0), "plate": ObjectPose((0.0, 0.0, 0.75), 0.0),
             "bread": ObjectPose((0.0, 0.0, 0.77), 0.0), "soup": ObjectPose((0.0, 0.0, 0.77), 0.0)}
    verdict = check_snippet(Snippet("serve", "hall", (frame,), (poses,)), hall)
    assert [(f.kind, f.instances, f.detail) for f in verdict.failures if f.kind == "description"] == [
        ("description", ("plate", "bread", "soup"), "capacity: has 2 items on its top 'top' (bread, soup), more than "
         "its capacity of 1")]
    assert [f.instances for f in verdict.failures if f.kind == "collision"] == [("bread", "soup")]


def test_the_check_reports_glasses_that_collide_on_a_tray_or_stand_on_the_wrong_top(hall):
    frame = crowded_tray(2)
    poses = {"table": ObjectPose((0.0, 0.0, 0.0), 0.0), "tray": ObjectPose((0.0, 0.0, 0.75), 0.0),
             "glass-1": ObjectPose((0.0, 0.0, 0.77), 0.0), "glass-2": ObjectPose((0.05, 0.0, 0.77), 0.0)}
    verdict = check_snippet(Snippet("serve", "hall", (frame,), (poses,)), hall)
    assert [(f.kind, f.instances, round(f.depth, 3)) for f in verdict.failures] == [
        ("collision", ("glass-1", "glass-2"), 0.03)]
    shelf = G.build([("table", "table"), ("cabinet", "cabinet"), ("cup", "cup")], [("cup", "cabinet", "shelved")])
    on_top = {"table": ObjectPose((0.0, 0.0, 0.0), 0.0), "cabinet": ObjectPose((1.5, 0.0, 0.0), 0.0),
              "cup": ObjectPose((1.5, 0.0, 0.9), 0.0)}
    verdict = check_snippet(Snippet("serve", "hall", (shelf,), (on_top,)), hall)
    assert [(f.kind, f.instances) for f in verdict.failures] == [("unsupported", ("cup", "cabinet"))]
    assert "the shelf of cabinet at 0.450 m" in verdict.failures[0].detail


def test_the_room_holds_a_held_tray_s_glasses(hall):
    result = instantiate(compile_constraints(hall, carried_then_set_down()), seed=3)
    room = shapely_box(-2.5, -2.0, 2.5, 2.0)
    for k in (0, 1):
        assert all(room.covers(outline(hall, result.snippet, g, k)) for g, _ in GLASSES)
