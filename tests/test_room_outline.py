"""Rooms that are not rectangles (issue 14): ``room: {outline: [...]}`` from the spec language through the
solver, the independent check, the animation and the exports; and points and coordinates in expressions
(``point(x, y)``, ``x(p)``, ``y(p)``, ``z(p)``)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from app import cli
from app.animation import _Grid
from app.check import check_snippet
from app.export import gltf, viewer
from constraints.compiler import compile_constraints
from constraints.reference import ReferenceEvaluator
from constraints.testing import placement_costs
from dsl.errors import SpecError
from dsl.geometry import Room, outline_problem
from dsl.spec import INSIDE_OUTLINE, load_spec, parse_spec
from snippet.io import read_snippet
from snippet.model import KeyframeDescription, ObjectPose

ROOT = Path(__file__).resolve().parent.parent
HEADER = "format: activity-snippets/spec\nversion: 1\nvenue: {venue}\n"
# an L: the rectangle [-3, 3] x [-2, 2] with its north-east corner (x > 1, y > 0) cut away
L_OUTLINE = [[-3, -2], [3, -2], [3, 0], [1, 0], [1, 2], [-3, 2]]
DESK = f"""{HEADER.format(venue="lbar")}room:
  outline: {json.dumps(L_OUTLINE)}
  doors: [{{at: [1.5, -2], width: 0.9}}]
nodes:
  desk: {{kind: furniture, footprint: {{box: [1.4, 0.2]}}}}
  man: {{kind: character}}
edges:
  near: {{reverse: near of, templates: [{{kind: position, D: 1, d: 'dist(u.position, v.position)'}}]}}
"""


def _l_spec():
    return parse_spec(DESK, "lbar.yaml")


# -- the room's geometry ------------------------------------------------------------------------------------


def test_an_outline_given_clockwise_is_kept_counter_clockwise_with_its_walls_facing_out():
    clockwise = Room((6.0, 4.0), corners=tuple(reversed([tuple(p) for p in L_OUTLINE])))
    assert clockwise.outline() == Room((6.0, 4.0), corners=tuple(map(tuple, L_OUTLINE))).outline()
    walls = clockwise.walls()
    assert len(walls.segments) == 6
    for (a, b), (nx, ny) in zip(walls.segments, walls.normals, strict=True):  # a step out is off the floor
        middle = ((a[0] + b[0]) / 2 + 0.01 * nx, (a[1] + b[1]) / 2 + 0.01 * ny)
        assert not clockwise.contains(middle)
    assert clockwise.bounds == (-3.0, -2.0, 3.0, 2.0)


def test_named_walls_are_the_edges_facing_that_way():
    room = Room((6.0, 4.0), corners=tuple(map(tuple, L_OUTLINE)))
    assert room.wall("north").segments == (((3.0, 0.0), (1.0, 0.0)), ((1.0, 2.0), (-3.0, 2.0)))
    assert room.wall("east").segments == (((3.0, -2.0), (3.0, 0.0)), ((1.0, 0.0), (1.0, 2.0)))
    assert room.wall("west").segments == (((-3.0, 2.0), (-3.0, -2.0)),)
    slanted = Room((2.0, 2.0), corners=((-1, -1), (1, -1), (0, 1)))  # a triangle: its two slanted edges are none
    assert slanted.wall("north").segments == slanted.wall("east").segments == ()
    assert len(slanted.wall("south").segments) == 1


def test_depth_is_the_distance_to_the_nearest_edge_negative_outside():
    room = Room((6.0, 4.0), corners=tuple(map(tuple, L_OUTLINE)))
    assert room.depth((0.0, 0.0)) == pytest.approx(1.0)
    assert room.depth((2.0, 1.0)) == pytest.approx(-1.0)  # in the notch
    assert room.depth((-2.5, 1.5)) == pytest.approx(0.5)


@pytest.mark.parametrize("corners, problem", [
    (((0, 0), (1, 0)), "at least 3 corners"),
    (((0, 0), (1, 0), (1, 0), (0, 1)), "corner 2 is corner 1 again"),
    (((0, 0), (2, 0), (0, 2), (2, 2)), "crosses (or touches)"),
    (((0, 0), (2, 0), (1, 0), (1, 1)), "fold back"),
    (((0, 0), (2, 0), (2, 2), (1, 0.0), (0, 2)), "crosses (or touches)"),  # a corner touching an edge
    (((0, 0), (1, 0), (2, 0)), "fold back"),
])
def test_outlines_that_are_no_simple_polygon_are_refused(corners, problem):
    found = outline_problem(corners)
    assert found is not None and problem in found[1]


def test_simple_outlines_pass_either_way_round():
    assert outline_problem(tuple(map(tuple, L_OUTLINE))) is None
    assert outline_problem(tuple(reversed([tuple(p) for p in L_OUTLINE]))) is None


# -- the spec: layout, errors, the rule that keeps all inside -----------------------------------------------


def test_the_spec_reads_an_outline_and_adds_the_rule_that_keeps_footprints_inside():
    spec = _l_spec()
    assert spec.room.shaped and spec.room_size == (6.0, 4.0)
    assert [rule.name for rule in spec.placement] == [INSIDE_OUTLINE]
    assert [t.name for t in spec.placement_for(spec.categories["desk"])] == ["footprint inside the outline"]
    # a rectangle keeps no such rule: its bounds are the room
    rectangle = parse_spec(DESK.replace(f"outline: {json.dumps(L_OUTLINE)}", "size: [6, 4]"), "r.yaml")
    assert not rectangle.room.shaped and rectangle.placement == ()


def _error(text: str) -> str:
    with pytest.raises(SpecError) as caught:
        parse_spec(text, "lbar.yaml")
    return str(caught.value)


@pytest.mark.parametrize("old, new, where, words", [
    (json.dumps(L_OUTLINE), "[[0, 0], [2, 0], [0, 2], [2, 2]]", "lbar.yaml:5:21: room.outline[1]:", "crosses"),
    (json.dumps(L_OUTLINE), "[[-1, -1], [1, -1]]", "lbar.yaml:5:12: room.outline:", "at least 3 corners"),
    (json.dumps(L_OUTLINE), "[[1, 1], [3, 1], [3, 3]]", "lbar.yaml:5:12: room.outline:", "origin (0, 0) must lie"),
    (json.dumps(L_OUTLINE), "[[-1, -1], [1, -1], [1, -1], [0, 1]]", "lbar.yaml:5:32: room.outline[2]:",
     "corner 2 is corner 1 again"),
    ("room:\n", "room:\n  size: [6, 4]\n", "lbar.yaml:5:9: room.size:", "a size (a rectangle centred on the origin)"),
    ("at: [1.5, -2]", "at: [2, 1]", "lbar.yaml:6:16: room.doors[0].at:", "not on a wall of the room's outline"),
    ("box: [1.4, 0.2]", "box: [4.2, 0.2]", "lbar.yaml:8:38: nodes.desk.footprint:", "outline's deepest point"),
    ("[[-3, -2]", "[['a', -2]", "lbar.yaml:5:14: room.outline[0][0]:", "number"),
])
def test_bad_outlines_are_one_message_at_the_place(old, new, where, words):
    assert old in DESK
    message = _error(DESK.replace(old, new, 1))
    assert message.startswith(where), message
    assert words in message


def test_a_bad_outline_on_the_command_line_is_exit_2_without_a_traceback(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(DESK.replace(json.dumps(L_OUTLINE), "[[0, 0], [2, 0], [0, 2], [2, 2]]"))
    assert cli.main(["compile", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:5:21: room.outline[1]: this outline is no room's floor" in err and "Traceback" not in err


def test_a_spec_that_extends_may_give_an_outline_for_the_base_size(tmp_path):
    (tmp_path / "l.yaml").write_text(HEADER.format(venue="restaurant") + f"extends: {ROOT / 'specs/restaurant.yaml'}\n"
                                     "room:\n  outline: [[-4, -3], [4, -3], [4, 0], [1.5, 0], [1.5, 3], [-4, 3]]\n")
    spec = load_spec(tmp_path / "l.yaml")
    assert spec.room.shaped and spec.center == "table" and spec.room.doors == load_spec(
        ROOT / "specs/restaurant.yaml").room.doors
    (tmp_path / "back.yaml").write_text(HEADER.format(venue="restaurant") + "extends: l.yaml\nroom: {size: [8, 6]}\n")
    assert not load_spec(tmp_path / "back.yaml").room.shaped


# -- the cost that keeps a footprint in the L: vectorised, the oracle and the check agree -------------------


def _pose_state(spec, category: str, x: float, y: float, yaw: float):
    frames = [KeyframeDescription.build([("u", category)], [])]
    compiled = compile_constraints(spec, frames)
    state = compiled.zero_state()
    state[0, 0, 0, :4] = x, y, 0.0, yaw
    return compiled, state


# (x, y, yaw) of the 1.4 x 0.2 desk, and whether it lies in the L: the last one has every corner inside, the
# L's inner corner (1, 0) 3 cm into it (it straddles the notch's corner at 45 degrees)
DESKS = [((-1.0, -1.0, 0.0), True), ((0.2, 0.5, math.pi / 2), True), ((1.5, 0.5, 0.0), False),
         ((2.5, -0.2, 0.0), False), ((0.95, -0.05, -math.pi / 4), False)]


@pytest.mark.parametrize("pose, inside", DESKS)
def test_the_rule_is_zero_exactly_when_the_footprint_lies_in_the_l(pose, inside):
    spec = _l_spec()
    compiled, state = _pose_state(spec, "desk", *pose)
    vectorised = np.concatenate([g.costs(state, None) for g in compiled.groups], axis=1)[0]
    values = ReferenceEvaluator(compiled).values(state[0])
    footprint = Polygon(spec.categories["desk"].footprint.polygon())
    placed = shapely.affinity.translate(shapely.affinity.rotate(footprint, pose[2], origin=(0, 0), use_radians=True),
                                        pose[0], pose[1])
    room = Polygon(L_OUTLINE)
    assert room.covers(placed) == inside  # shapely's word on it
    assert (vectorised[0] == 0.0) == inside and (values[0] <= 1e-12) == inside
    assert vectorised[0] == pytest.approx(1 - math.exp(-values[0]), abs=1e-9)  # Eq. 6 of the oracle's distance


def test_the_straddling_desk_has_every_corner_inside_but_the_inner_corner_in_it():
    spec = _l_spec()
    (x, y, yaw), _ = DESKS[-1]
    c, s = math.cos(yaw), math.sin(yaw)
    corners = [(x + c * px - s * py, y + s * px + c * py) for px, py in spec.categories["desk"].footprint.polygon()]
    assert all(spec.room.contains(p) for p in corners)
    assert placement_costs(spec, _placed("desk", x, y, yaw))["footprint inside the outline"] > 0.02


def _placed(category, x, y, yaw):
    from constraints.testing import place
    return place(category, x, y, facing=yaw)


def test_the_check_finds_a_footprint_in_the_notch(tmp_path):
    spec = _l_spec()
    frames = [KeyframeDescription.build([("desk", "desk")], [])]
    from snippet.model import Snippet
    for (x, y, yaw), inside in DESKS:
        snippet = Snippet("test", spec.venue, frames, poses=[{"desk": ObjectPose((x, y, 0.0), yaw)}])
        kinds = [f.kind for f in check_snippet(snippet, spec, walks=False).failures]
        assert ("out-of-room" in kinds) == (not inside), (x, y, yaw, kinds)


# -- the solver, the check and the walks on an L ------------------------------------------------------------

# the restaurant with its north-east quarter cut away: the table at the centre is 1 m from the notch, so its
# chairs, customers and the waitress must all find room west and south of it
L_RESTAURANT = "room:\n  outline: [[-4, -3], [4, -3], [4, -0.5], [1, -0.5], [1, 3], [-4, 3]]\n"


@pytest.fixture(scope="module")
def l_restaurant(tmp_path_factory):
    folder = tmp_path_factory.mktemp("l-restaurant")
    path = folder / "l-restaurant.yaml"
    path.write_text(HEADER.format(venue="restaurant") + f"extends: {ROOT / 'specs/restaurant.yaml'}\n" + L_RESTAURANT)
    out = folder / "snippet.json"
    code = cli.main(["instantiate", str(ROOT / "examples/serve-food.json"), "--spec", str(path), "-o", str(out),
                     "--iterations", "1500", "--quiet", "--seed", "1"])
    assert code == 0
    return path, out


def test_every_footprint_of_an_instantiated_snippet_stays_in_the_l(l_restaurant, capsys):
    path, out = l_restaurant
    capsys.readouterr()
    assert cli.main(["check", str(out), "--spec", str(path), "--json"]) == 0  # walks and all
    verdict = json.loads(capsys.readouterr().out)
    assert verdict["passed"] and not [f for f in verdict["failures"] if f["kind"] == "out-of-room"]
    # shapely, from the files alone: every instance's footprint in the L at every keyframe
    spec = load_spec(path)
    snippet = read_snippet(out)
    room = Polygon(spec.room.outline())
    notch = Polygon([(1, -0.5), (4, -0.5), (4, 3), (1, 3)])
    for frame in snippet.poses:
        for node_id, pose in frame.items():
            x, y, _ = pose.position
            assert room.buffer(0.01).covers(shapely.Point(x, y)) and not notch.buffer(-0.01).covers(
                shapely.Point(x, y)), (node_id, x, y)


def test_a_snippet_moved_into_the_notch_is_out_of_the_room(l_restaurant):
    path, out = l_restaurant
    spec, snippet = load_spec(path), read_snippet(out)
    frame = dict(snippet.poses[0])
    chair = next(i for i in frame if i.startswith("chair"))
    frame[chair] = ObjectPose((2.5, 1.5, 0.0), 0.0)  # well inside the rectangle, in the L's notch
    moved = type(snippet)(snippet.label, snippet.venue, snippet.keyframes, poses=[frame, *snippet.poses[1:]])
    failures = [f for f in check_snippet(moved, spec, walks=False).failures if f.kind == "out-of-room"]
    assert [f.instances for f in failures] == [(chair,)] and "outline" in failures[0].detail


def test_random_starts_and_grid_keep_off_the_notch(l_restaurant):
    from solver.problem import Problem
    path, _ = l_restaurant
    spec = load_spec(path)
    snippet = read_snippet(ROOT / "examples/serve-food.json")
    problem = Problem(compile_constraints(spec, snippet.keyframes))
    X = problem.random_params(np.random.default_rng(0), 64, "2d")
    for var in problem.variables:
        if "x" in var.params:
            assert problem.inside_floor(X[:, var.params["x"]], X[:, var.params["y"]]).all()
    grid = _Grid(spec.room_size, 0.1, spec.room)
    notch = (grid.gx > 1.05) & (grid.gy > -0.45)
    assert (grid.walls[notch] < 0).all() and (grid.walls[~notch & (grid.gx < 0.9)] > 0).all()


# -- exports: the floor is the outline ----------------------------------------------------------------------


def test_gltf_floor_and_page_follow_the_outline(l_restaurant):
    path, out = l_restaurant
    spec, snippet = load_spec(path), read_snippet(out)
    data = viewer.viewer_data(snippet, spec, _animation(snippet, spec))
    corners = np.asarray(data["outline"]).reshape(-1, 2)
    assert Polygon(corners).equals(Polygon(spec.room.outline()))
    lines = np.asarray(data["floorGrid"]).reshape(-1, 4)
    middles = (lines[:, :2] + lines[:, 2:]) / 2
    assert all(spec.room.depth(tuple(m)) >= -1e-9 for m in middles)  # no grid line across the notch
    assert len(gltf.wall_outlines(spec)) == 7  # six edges, the south one split by the door
    html = viewer.render_html(snippet, spec, _animation(snippet, spec))
    assert "floorOutline" in html


def test_a_rectangle_page_has_no_outline_module():
    spec = load_spec(ROOT / "specs/restaurant.yaml")
    snippet = read_snippet(ROOT / "examples/take-orders.json")
    assert "outline" not in viewer.viewer_data(_posed(snippet), spec, _animation(_posed(snippet), spec))


def _posed(snippet):
    """A snippet with every instance posed at the origin, enough for the page's data."""
    from snippet.model import CharacterPose, Snippet
    poses = [{n.id: CharacterPose((0.0, 0.0, 0.0), 0.0, 0.0) if n.category in ("customer", "waiter", "waitress")
              else ObjectPose((0.0, 0.0, 0.0), 0.0) for n in frame.nodes} for frame in snippet.keyframes]
    return Snippet(snippet.label, snippet.venue, snippet.keyframes, poses=poses)


def _animation(snippet, spec):
    from app.animation import animate
    return animate(snippet, spec)


# -- points and coordinates ---------------------------------------------------------------------------------


POINTS = HEADER.format(venue="office") + """room: {size: [6, 4]}
nodes:
  desk: {kind: furniture, footprint: {box: [0.6, 1.2]}}
edges:
  near: {reverse: near of, templates: [{kind: position, D: 1, d: 'dist(u.position, v.position)'}]}
placement:
  - name: p
    templates:
      - {name: d, kind: position, D: 0, d: 'EXPR'}
"""


@pytest.mark.parametrize("expression, pose, value", [
    ("abs(dist(u.side(back), west_wall) - 0.9) + abs(y(u.position) - 1)", (-1.8, 1.0, 0.0), 0.0),
    ("abs(dist(u.side(back), west_wall) - 0.9)", (0.0, 0.0, 0.0), 1.8),
    ("dist(u.position, point(1.5, -0.8))", (1.5, 0.2, 0.0), 1.0),
    ("dist(point(1.5, -0.8), u.footprint)", (1.5, 0.2, 0.0), 0.4),
    ("x(u.position) + 2 * y(u.position)", (0.5, 0.25, 0.0), 1.0),
    ("z(point(1, 2, 0.75)) + x(point(3, 4))", (0.0, 0.0, 0.0), 3.75),
    ("dist3(u.position, point(0, 0, 1))", (0.0, 0.0, 0.0), 1.0),
    ("dot(dir(u.position, point(2, 0)), u.forward)", (0.0, 0.0, math.pi), -1.0),
])
def test_points_and_coordinates_compile_vectorised_and_in_the_oracle(expression, pose, value):
    spec = parse_spec(POINTS.replace("EXPR", expression), "office.yaml")
    compiled, state = _pose_state(spec, "desk", *pose)
    assert ReferenceEvaluator(compiled).values(state[0])[0] == pytest.approx(value, abs=1e-9)
    cost = float(compiled.groups[0].costs(state, None)[0, 0])
    assert cost == pytest.approx(1 - math.exp(-value) if value > 0 else 0.0, abs=1e-9)


@pytest.mark.parametrize("expression, message", [
    ("x(u.forward)", "x(vector) does not fit; use x(point)"),
    ("point(1)", "point(scalar) does not fit; use point(scalar, scalar) | point(scalar, scalar, scalar)"),
    ("dist(u.position, point(1, u.position))", "point(scalar, point) does not fit"),
    ("y(1)", "y(scalar) does not fit; use y(point)"),
])
def test_points_are_typed(expression, message):
    with pytest.raises(SpecError) as caught:
        parse_spec(POINTS.replace("EXPR", expression), "office.yaml")
    assert message in str(caught.value) and str(caught.value).startswith("office.yaml:12:")


def test_a_coordinate_of_a_fixed_point_is_static_but_of_a_position_is_not():
    ok = POINTS.replace("D: 0, d: 'EXPR'", "D: 'x(point(0.5, 0))', d: 'dist(u.position, point(0, 0))'")
    spec = parse_spec(ok, "office.yaml")
    assert spec.placement[0].templates[0].D_expr is not None
    bad = POINTS.replace("D: 0, d: 'EXPR'", "D: 'x(u.position)', d: 'dist(u.position, point(0, 0))'")
    with pytest.raises(SpecError, match="D must not depend on poses"):
        parse_spec(bad, "office.yaml")


def test_the_gltf_floor_is_the_outline_and_validates(l_restaurant, tmp_path):
    import pygltflib

    from tests.gltf_tools import assert_valid
    path, out = l_restaurant
    spec, snippet = load_spec(path), read_snippet(out)
    data = gltf.export_glb(snippet, spec)
    glb = tmp_path / "l.glb"
    glb.write_bytes(data)
    assert_valid(glb, required=False)
    document = pygltflib.GLTF2.load_from_bytes(data)
    floor = next(m for m in document.meshes if m.name == "floor")
    accessor = document.accessors[floor.primitives[0].attributes.POSITION]
    view = document.bufferViews[accessor.bufferView]
    blob = document.binary_blob()
    start = view.byteOffset + (accessor.byteOffset or 0)
    points = np.frombuffer(blob[start:start + accessor.count * 12], dtype=np.float32).reshape(-1, 3)
    top = {(round(float(x), 4), round(float(-z), 4)) for x, y, z in points if abs(y) < 1e-6}  # y-up: (x, z, -y)
    assert top == {(float(x), float(y)) for x, y in spec.room.outline()}


def test_the_play_session_refuses_the_notch_and_draws_the_outline(l_restaurant):
    from app.interactive.session import IllegalAction, Session, session_state
    from generator.checkpoint import load_model
    path, _ = l_restaurant
    spec = load_spec(path)
    session = Session(load_model(ROOT / "generator" / "models" / "venues.pt"), spec, "serve food", seed=0)
    state = session_state(session)
    assert np.asarray(state["outline"]).reshape(-1, 2).tolist() == [list(c) for c in spec.room.outline()]
    with pytest.raises(IllegalAction, match="outside"):
        session.move(2.5, 1.5)  # inside the bounding box, in the notch
