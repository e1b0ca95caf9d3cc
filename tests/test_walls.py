"""Walls, doors and placement rules: the room in the spec language, its costs, the solver and the walks."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Polygon

from app.animation import animate
from constraints import evaluate
from constraints import geometry as geo
from constraints import reference as ref
from constraints.compiler import compile_constraints
from constraints.testing import place, placement_costs
from dsl.errors import SpecError
from dsl.geometry import Door, Footprint, Room
from dsl.parser import parse_expression
from dsl.spec import load_spec, parse_spec
from snippet.model import KeyframeDescription, Snippet
from snippet.state import pose_row
from solver.pipeline import instantiate

KITCHEN = "specs/kitchen.yaml"

SHELVES = """format: activity-snippets/spec
version: 1
venue: store room
room: {size: [4.0, 3.0], doors: [{at: [0.0, -1.5], width: 1.0}]}
nodes:
  clerk: {kind: character}
  shelf: {kind: furniture, footprint: {box: [0.4, 1.0]}, bands: [{from: 0.0, to: 1.8}]}
  crate: {kind: furniture, footprint: {box: [0.5, 0.5]}, bands: [{from: 0.0, to: 0.5}]}
edges:
  next to:
    reverse: has next to it
    templates:
      - {name: near, kind: position, D: 0.5, d: "dist(u.position, nearest(v.boundary, u.position))"}
  walking: {self: true}
placement:
  - name: against a wall
    when: u is shelf
    templates:
      - {name: back to a wall, kind: position, D: 0.0, d: "dist(u.side(back), walls)", weight: 5}
      - {name: facing the room, kind: orientation, s: "dot(u.forward, -normal(walls, u.position))", weight: 5}
      - {name: within the room, kind: position, D: 0.0, d: "overhang(u.footprint, room)", weight: 5}
"""


def shelves():
    return parse_spec(SHELVES, "store.yaml")


# -- the room's geometry ------------------------------------------------------------------------------------


def test_doors_cut_the_walls_and_the_normals_point_out_of_the_room():
    room = Room((4.0, 3.0), (Door((0.0, -1.5), 1.0), Door((2.0, 0.5), 0.6)))
    walls = room.walls()
    total = sum(math.dist(a, b) for a, b in walls.segments)
    assert total == pytest.approx(2 * (4.0 + 3.0) - 1.0 - 0.6)
    floor = Polygon(room.outline())
    for (a, b), (nx, ny) in zip(walls.segments, walls.normals, strict=True):
        mid = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
        assert floor.contains(shapely.Point(mid[0] - 0.01 * nx, mid[1] - 0.01 * ny))  # inward is inside
        assert not floor.contains(shapely.Point(mid[0] + 0.01 * nx, mid[1] + 0.01 * ny))
    # no wall covers a door's opening
    for door in room.doors:
        opening = shapely.Point(door.at).buffer(door.width / 2 - 1e-6)
        assert all(LineString(seg).intersection(opening).length < 1e-6 for seg in walls.segments)


@pytest.mark.parametrize("seed", range(5))
def test_shape_distance_is_what_shapely_measures(seed):
    """dist(shape, shape) of both evaluators against shapely's distance between the posed polygons."""
    rng = np.random.default_rng(seed)
    boxes = [Footprint("box", size=(0.6, 0.4)), Footprint("box", size=(1.2, 0.2)), Footprint("circle", radius=0.3)]
    for _ in range(40):
        first, second = boxes[rng.integers(3)], boxes[rng.integers(3)]
        pose_a = np.array([*rng.uniform(-1, 1, 2), 0.0, rng.uniform(-np.pi, np.pi), 0.0])
        pose_b = np.array([*rng.uniform(-1, 1, 2), 0.0, rng.uniform(-np.pi, np.pi), 0.0])
        batch = geo.shape_distance_xy(evaluate.local_shape(first).posed(geo.ArrayPoses(pose_a[None, None])),
                                      evaluate.local_shape(second).posed(geo.ArrayPoses(pose_b[None, None])))
        scalar = ref.shape_distance(ref.local_shape(first).posed(ref.Pose(*pose_a)),
                                    ref.local_shape(second).posed(ref.Pose(*pose_b)))
        want = _shapely(first, pose_a).distance(_shapely(second, pose_b))
        tolerance = 1e-9 if first.shape == second.shape == "box" else 2e-3  # shapely's circles are polygons
        assert float(np.asarray(batch).reshape(-1)[0]) == pytest.approx(want, abs=tolerance)
        assert scalar == pytest.approx(want, abs=tolerance)


def test_two_crossing_bars_are_at_distance_zero_though_no_corner_is_inside_the_other():
    bar = Footprint("box", size=(2.0, 0.1))
    a = evaluate.local_shape(bar).posed(geo.ArrayPoses(np.zeros((1, 1, 5))))
    b = evaluate.local_shape(bar).posed(geo.ArrayPoses(np.array([[[0.0, 0.0, 0.0, math.pi / 2, 0.0]]])))
    assert float(geo.shape_distance_xy(a, b)[0, 0]) == 0.0
    assert ref.shape_distance(ref.local_shape(bar).posed(ref.Pose(0, 0, 0, 0, 0)),
                              ref.local_shape(bar).posed(ref.Pose(0, 0, 0, math.pi / 2, 0))) == 0.0


def _shapely(footprint: Footprint, pose) -> shapely.Geometry:
    x, y, _, yaw, _ = pose
    if footprint.shape == "circle":
        return shapely.Point(x, y).buffer(footprint.radius, 256)
    c, s = math.cos(yaw), math.sin(yaw)
    return Polygon([(x + c * px - s * py, y + s * px + c * py) for px, py in footprint.polygon()])


def test_walls_and_room_in_an_expression_agree_between_the_evaluators():
    spec = shelves()
    shelf = spec.categories["shelf"]
    rng = np.random.default_rng(3)
    for text in ("dist(u.side(back), walls)", "dot(u.forward, -normal(walls, u.position))",
                 "overhang(u.footprint, room)", "dist(u.position, walls)", "dist(u.side(back), north_wall)",
                 "dot(u.forward, -normal(south_wall, u.position))", "dist(u.position, west_wall)"):
        node = parse_expression(text)
        batch = evaluate.compile_expression(node, shelf, shelf, spec.room)
        scalar = ref.scalar_expression(node, shelf, shelf, spec.room)
        poses = np.concatenate([rng.uniform(-2.2, 2.2, (20, 1, 2)), np.zeros((20, 1, 1)),
                                rng.uniform(-np.pi, np.pi, (20, 1, 1)), np.zeros((20, 1, 1))], axis=-1)
        got = batch(poses, poses)[:, 0]
        want = [scalar(ref.Pose(*p[0]), ref.Pose(*p[0])) for p in poses]
        assert np.allclose(got, want, atol=1e-9), text


# -- placement templates ------------------------------------------------------------------------------------


def test_a_fixture_flush_against_a_wall_facing_the_room_costs_nothing():
    # the oven's back at the north wall (y = 2.1), facing south into the room
    assert placement_costs(KITCHEN, place("oven", 1.0, 2.1 - 0.3, facing=-math.pi / 2)) == \
        {"back to a wall": 0.0, "facing the room": 0.0, "within the room": 0.0}


def test_each_placement_cost_grows_with_its_violation():
    away = [placement_costs(KITCHEN, place("oven", 1.0, 1.8 - gap, facing=-math.pi / 2))["back to a wall"]
            for gap in (0.0, 0.05, 0.2, 0.6)]
    assert away[0] == 0.0 and all(a < b for a, b in zip(away, away[1:], strict=False))
    turned = [placement_costs(KITCHEN, place("oven", 1.0, 1.8, facing=-math.pi / 2 + turn))["facing the room"]
              for turn in (0.0, 0.3, 1.0, math.pi)]
    assert turned[0] == pytest.approx(0.0, abs=1e-12) and all(a < b for a, b in zip(turned, turned[1:], strict=False))
    assert turned[-1] == pytest.approx(1.0)
    out = [placement_costs(KITCHEN, place("oven", 1.0, 1.8 + poke, facing=-math.pi / 2))["within the room"]
           for poke in (0.0, 0.05, 0.2)]
    assert out[0] == 0.0 and out[1] == pytest.approx(-math.expm1(-0.05)) and out[2] > out[1]


def test_a_counter_is_square_to_the_walls_at_every_quarter_turn_and_not_between():
    square = [placement_costs(KITCHEN, place("counter", 0.5, 0.2, facing=q * math.pi / 2))["square"] for q in range(4)]
    assert max(square) == pytest.approx(0.0, abs=1e-12)
    assert placement_costs(KITCHEN, place("counter", 0.5, 0.2, facing=math.pi / 4))["square"] == pytest.approx(1.0)


def test_furniture_placement_is_one_constraint_and_a_characters_is_one_per_keyframe():
    spec = parse_spec(SHELVES + """  - name: clear of the walls
    when: u is clerk
    templates:
      - {name: half a metre in, kind: position, D: 0.0, d: "max(0.5 - dist(u.position, walls), 0)"}
""", "store.yaml")
    frames = [KeyframeDescription.build([("s", "shelf"), ("c", "clerk")], [("c", "s", "next to")])] * 3
    compiled = compile_constraints(spec, frames)
    placed = [c for c in compiled.constraints if c.edge in ("against a wall", "clear of the walls")]
    assert sorted({(c.u, c.frame) for c in placed}) == [("c", 0), ("c", 1), ("c", 2), ("s", 0)]
    assert all(c.u == c.v for c in placed)


@pytest.mark.parametrize(("more", "message"), [
    ("placement: [{name: p, templates: [{kind: attachment, parent: u, anchor: position}]}]",
     "a placement template is a position or an orientation template"),
    ("placement: [{name: p, when: u is shelf, templates: [{kind: orientation, s: 'dot(u.forward, v.forward)'}]}]",
     "a placement template is about u alone: write u, not v"),
    ("placement: [{name: p, when: u is shelf, templates: [{kind: position, D: 0, d: 'dist(u.seat, walls)'}]}]",
     "has no seat"),
    ("placement: [{name: p, when: u is sofa, templates: [{kind: position, D: 0, d: 'dist(u.position, walls)'}]}]",
     "unknown category, kind or role 'sofa'"),
])
def test_a_broken_placement_rule_is_one_message_at_its_place(more, message):
    text = SHELVES.split("placement:")[0] + more + "\n"
    with pytest.raises(SpecError) as info:
        parse_spec(text, "store.yaml")
    assert message in info.value.message
    assert info.value.line == text.count("\n")  # the placement line, the last one


def test_furniture_larger_than_half_the_room_is_a_compile_error_not_a_crash():
    text = SHELVES.replace("room: {size: [4.0, 3.0], doors: [{at: [0.0, -1.5], width: 1.0}]}",
                           "room: {size: [2.0, 2.0]}")
    text = text.replace("box: [0.4, 1.0]", "box: [2.0, 0.9]")
    with pytest.raises(SpecError) as info:
        parse_spec(text, "ward.yaml")
    assert "'shelf' reaches 1.1 m from its centre, more than half of the 2 x 2 m room" in info.value.message
    assert info.value.line == 7


def test_a_door_off_the_walls_is_refused():
    with pytest.raises(SpecError) as info:
        parse_spec(SHELVES.replace("at: [0.0, -1.5]", "at: [0.0, -1.2]"), "store.yaml")
    assert "is not on a wall of the 4 x 3 m room" in info.value.message


# -- the solver puts walled furniture against the walls, judged by shapely ------------------------------------


def _flush(spec, pose, category) -> tuple[float, float]:
    """(gap between the back side and the nearest wall, angle in degrees between forward and the inward normal),
    measured with shapely from the pose alone."""
    x, y, _, yaw, _ = pose_row(pose)
    c, s = math.cos(yaw), math.sin(yaw)
    (ax, ay), (bx, by) = category.sides["back"]
    back = LineString([(x + c * ax - s * ay, y + s * ax + c * ay), (x + c * bx - s * by, y + s * bx + c * by)])
    floor = shapely.geometry.polygon.orient(Polygon(spec.room.outline()))  # counter-clockwise
    gap = back.distance(floor.exterior)
    # the inward normal of the wall nearest to the back side's middle: its direction turned left
    middle = back.interpolate(0.5, normalized=True)
    corners = list(floor.exterior.coords)
    walls = [LineString(pair) for pair in zip(corners, corners[1:], strict=False)]
    wall = min(walls, key=middle.distance)
    (x0, y0), (x1, y1) = wall.coords
    inward = np.array([-(y1 - y0), x1 - x0]) / wall.length
    angle = math.degrees(math.acos(np.clip(c * inward[0] + s * inward[1], -1.0, 1.0)))
    return gap, angle


@pytest.mark.parametrize("seed", range(3))
def test_the_solver_puts_every_shelf_flush_against_a_wall_facing_the_room(seed):
    spec = shelves()
    nodes = [(f"shelf{i}", "shelf") for i in range(4)] + [("crate", "crate"), ("clerk", "clerk")]
    edges = [("clerk", "shelf0", "next to"), ("clerk", "crate", "next to")]
    snippet = Snippet("stock", "store room", (KeyframeDescription.build(nodes, edges),))
    compiled = compile_constraints(spec, snippet.keyframes)
    result = instantiate(compiled, seed=seed, iterations=1500, label="stock")
    poses = result.snippet.poses[0]
    floor = Polygon(spec.room.outline())
    for i in range(4):
        gap, angle = _flush(spec, poses[f"shelf{i}"], spec.categories["shelf"])
        assert gap <= 0.01 and angle <= 15.0, (f"shelf{i}", gap, angle)
        x, y, _, yaw, _ = pose_row(poses[f"shelf{i}"])
        body = _shapely(spec.categories["shelf"].footprint, (x, y, 0.0, yaw, 0.0))
        assert floor.buffer(0.01).contains(body)
    # the crate has no placement rule: nothing holds it at the centre, but nothing holds it to a wall either
    assert result.satisfied == result.total


# -- walkers leave through the door ---------------------------------------------------------------------------


def test_a_walker_who_leaves_goes_out_through_the_door():
    spec = load_spec(KITCHEN)
    frames = (KeyframeDescription.build([("c", "counter"), ("chef", "chef")], [("chef", "c", "next to")]),
              KeyframeDescription.build([("c", "counter")], []))
    compiled = compile_constraints(spec, frames)
    result = instantiate(compiled, seed=0, iterations=800, label="leave")
    motion = animate(result.snippet, spec)
    track = motion.tracks["chef"]
    last = track.positions[np.flatnonzero(track.visible)[-1]]
    door = spec.room.doors[0]
    assert math.dist(last[:2], door.at) <= door.width / 2 + 0.35, (last, door.at)
    # without the door, the same walk ends at the wall nearest to where the chef stood
    text = open(KITCHEN, encoding="utf-8").read()
    doorless = parse_spec(text.replace("  doors:", "  #").replace("    - {at: [0.0, -2.1], width: 0.9}", ""),
                          "kitchen.yaml")
    assert not doorless.room.doors
    track = animate(result.snippet, doorless).tracks["chef"]
    start, end = track.positions[0], track.positions[np.flatnonzero(track.visible)[-1]]
    hx, hy = doorless.room_size[0] / 2, doorless.room_size[1] / 2
    assert min(hx - abs(end[0]), hy - abs(end[1])) < 0.5
    assert math.dist(end[:2], start[:2]) <= math.dist(last[:2], start[:2]) + 1e-9


def test_an_explicit_centre_is_fixed_even_when_a_placement_rule_names_the_room():
    text = SHELVES.replace("room: {size: [4.0, 3.0],", "room: {size: [4.0, 3.0], center: crate,") + """  - name: square
    when: u is crate
    templates:
      - {name: square, kind: orientation, s: "2 * (2 * dot(u.forward, normal(walls, u.position)) ^ 2 - 1) ^ 2 - 1"}
"""
    spec = parse_spec(text, "store.yaml")
    nodes = [("shelf0", "shelf"), ("crate", "crate"), ("clerk", "clerk")]
    snippet = Snippet("stock", "store room", (KeyframeDescription.build(nodes, [("clerk", "crate", "next to")]),))
    result = instantiate(compile_constraints(spec, snippet.keyframes), seed=0, iterations=400, label="stock")
    assert pose_row(result.snippet.poses[0]["crate"]).tolist() == [0.0, 0.0, 0.0, 0.0, 0.0]
    # without room.center, the first furniture no placement rule names the room is fixed: here none is free
    free = parse_spec(text.replace(" center: crate,", ""), "store.yaml")
    result = instantiate(compile_constraints(free, snippet.keyframes), seed=0, iterations=400, label="stock")
    assert pose_row(result.snippet.poses[0]["crate"]).tolist() != [0.0, 0.0, 0.0, 0.0, 0.0]


# -- naming one wall ----------------------------------------------------------------------------------------------


NORTH = SHELVES.replace('d: "dist(u.side(back), walls)"', 'd: "dist(u.side(back), north_wall)"').replace(
    's: "dot(u.forward, -normal(walls, u.position))"', 's: "dot(u.forward, -normal(north_wall, u.position))"')


def test_one_wall_by_its_name_is_that_side_of_the_room():
    spec = parse_spec(NORTH, "store.yaml")
    room = spec.room
    assert [n for n in room.wall("south").normals] == [(0.0, -1.0), (0.0, -1.0)]  # cut by the door
    assert sum(math.dist(a, b) for a, b in room.wall("south").segments) == pytest.approx(4.0 - 1.0)
    assert room.wall("east").segments == (((2.0, -1.5), (2.0, 1.5)),)
    # a shelf with its back to the north wall costs nothing there and something against the west wall
    north = placement_costs(spec, place("shelf", 0.0, 1.5 - 0.2, facing=-math.pi / 2))
    west = placement_costs(spec, place("shelf", -2.0 + 0.2, 0.0, facing=0.0))
    assert north["back to a wall"] == 0.0 and north["facing the room"] == pytest.approx(0.0, abs=1e-12)
    assert west["back to a wall"] > 0.5 and west["facing the room"] == pytest.approx(0.5)
    # `walls` finds the nearest wall wherever the shelf stands
    assert placement_costs(shelves(), place("shelf", -2.0 + 0.2, 0.0, facing=0.0))["back to a wall"] == 0.0


def test_the_solver_puts_the_shelf_on_the_named_wall():
    spec = parse_spec(NORTH, "store.yaml")
    nodes = [("shelf", "shelf"), ("crate", "crate"), ("clerk", "clerk")]
    snippet = Snippet("stock", "store room", (KeyframeDescription.build(nodes, [("clerk", "shelf", "next to")]),))
    for seed in (0, 1, 2):
        result = instantiate(compile_constraints(spec, snippet.keyframes), seed=seed, iterations=600, label="stock")
        shelf = result.snippet.poses[0]["shelf"]
        assert shelf.position[1] == pytest.approx(1.5 - 0.2, abs=0.02)  # its back on y = 1.5
        assert abs(math.remainder(shelf.orientation + math.pi / 2, 2 * math.pi)) < math.radians(5)
        assert result.satisfied == result.total


def test_a_misspelt_wall_is_one_message_that_lists_the_names():
    with pytest.raises(SpecError) as info:
        parse_spec(NORTH.replace("north_wall, u.position", "nort_wall, u.position"), "store.yaml")
    assert "nort_wall" in info.value.message and "north_wall" in info.value.message
