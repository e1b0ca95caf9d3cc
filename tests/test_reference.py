"""The vectorised cost closures against the scalar reference evaluator (constraints/reference.py).

For random states of the shipped examples (every ``examples/*.json`` whose venue has a spec in
``specs/``) and of a small spec that uses every function and kind of shape, each constraint's cost
must be the same from the groups' closures, whichever way the batch reaches them, and from the plain
Python oracle that evaluates one state and one instance at a time.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from constraints.compiler import CompiledConstraints, StateBatch, compile_constraints
from constraints.reference import Pose as ReferencePose
from constraints.reference import ReferenceEvaluator, distance_to_shape, nearest, normal, place, reference_costs
from constraints.reference import _closed as reference_closed
from constraints.reference import local_shape as reference_local_shape
from dsl.geometry import Footprint
from dsl.signatures import ATTRIBUTES, FUNCTIONS, OPERATORS
from dsl.spec import load_spec, parse_spec
from snippet.io import read_snippet
from snippet.model import KeyframeDescription

ROOT = Path(__file__).resolve().parent.parent
TOLERANCE = 1e-9

# Every function, operator and kind of shape: a non-convex polygon footprint, an open polyline side
# of three points, a circle footprint, a circle top off the centre, a polygon top off the centre.
ZOO = """
format: activity-snippets/spec
version: 1
venue: zoo
room: {size: [6.0, 6.0]}
nodes:
  robot: {kind: character}
  counter:
    kind: furniture
    footprint: {polygon: [[-0.6, -0.6], [0.6, -0.6], [0.6, 0.0], [0.0, 0.0], [0.0, 0.6], [-0.6, 0.6]]}
    bands: [{from: 0.0, to: 0.9}]
    seat: {height: 0.9, offset: [-0.3, 0.3]}
    tops:
      round: {height: 0.9, footprint: {circle: 0.2}, offset: [-0.3, -0.3]}
      slab: {height: 0.8, footprint: {box: [0.4, 0.3]}, offset: [0.2, -0.3]}
    sides:
      bend: [[0.6, -0.6], [0.6, 0.0], [0.0, 0.0], [0.0, 0.6]]
      west: [[-0.6, -0.6], [-0.6, 0.6]]    # written clockwise: its normal is turned to face out
  stool:
    kind: furniture
    footprint: {circle: 0.2}
    bands: [{from: 0.0, to: 0.5}]
    seat: {height: 0.5}
  cup: {kind: item, footprint: {box: [0.1, 0.08]}, bands: [{from: 0.0, to: 0.1}]}
edges:
  probe:
    reverse: probed by
    when: u is character and v is counter
    templates:
      - {name: boundary, kind: position, D: 0.3, d: "dist(u.position, nearest(v.boundary, u.position))"}
      - {name: inside, kind: position, D: 0.0, d: "dist(u.position, v.boundary)"}
      - {name: side, kind: position, D: 0.1, lambda: 1.5, d: "dist(u.position, v.side(bend))"}
      - {name: hand to side, kind: position, D: 0.2, d: "dist(u.hand, nearest(v.side(bend), u.position))"}
      - {name: round top, kind: position, D: "v.radius / 4", d: "dist(u.position, v.top(round))"}
      - {name: slab 3d, kind: position, D: "u.height * 0.1", d: "dist3(u.head, nearest(v.top(slab), u.head))"}
      - name: arithmetic
        kind: position
        D: 3.0
        d: >-
          norm((u.position - v.position) / 2 + 0.5 * u.forward) + abs(sin(pi * dist(u.hand, v.position)))
          + log(1 + dist(u.position, v.top)) - exp(-dist(u.head, v.position)) + 2 ^ min(dist(u.position,
          v.position), 1) + max(cos(dist(u.position, v.position)), 0.1, -3) + clip(dist(u.position, v.seat
          - v.forward * 0), 0, 2) - sqrt(dist(u.position, nearest(v.top(round), u.position)) + 1) * 0.1
      - {name: face, kind: orientation, s: "dot(u.forward, -normal(v.boundary, u.position))"}
      - {name: face side, kind: orientation, s: "dot(u.head_forward, -normal(v.side(bend), u.hand))"}
      - {name: face west, kind: orientation, s: "dot(u.forward, normal(v.side(west), u.position))"}
      - name: round normal
        kind: orientation
        s: "dot(unit(v.position - u.position + u.forward * 0.3), normal(v.top(round), u.position))"
      - name: towards
        kind: orientation
        s: "dot(dir(u.position, nearest(v.boundary, u.position)), normal(v.boundary, u.position)) * 1.5"
      - {name: on the slab, kind: position, D: 0.0, d: "overhang(u.footprint, v.top(slab))"}
      - {name: over the counter, kind: position, D: 0.1, d: "overhang(u.boundary, v.boundary)"}
      - {name: side in reach, kind: position, D: 0.5, d: "overhang(v.side(bend), u.boundary)"}
  visit:
    reverse: visited by
    when: u is character and v is stool
    templates:
      - {name: boundary, kind: position, D: 0.05, d: "dist(u.position, nearest(v.boundary, u.position))"}
      - {name: disc, kind: position, D: 0.0, d: "dist(u.hand, v.boundary)"}
      - {name: face, kind: orientation, s: "dot(u.forward, -normal(v.boundary, u.position))"}
      - {name: seat, kind: orientation, s: "dot(u.head_forward, dir(u.head, v.seat))"}
      - {name: within the stool, kind: position, D: 0.0, d: "overhang(u.footprint, v.boundary)"}
      - {name: not next to it, kind: position, D: 0.8, lambda: 1.25, d: "dist(u.hand, v.position)", at least: true}
  carry:
    reverse: carried by
    when: u is character and v is item
    templates:
      - {name: near, kind: position, D: 0.3, d: "dist(u.hand, nearest(v.boundary, u.hand))"}
      - {name: look, kind: orientation, s: "dot(u.head_forward, unit(v.position - u.head))"}
      - {name: in the arms, kind: position, D: 0.0, d: "overhang(v.footprint, u.boundary)"}
  rest:
    reverse: rested on by
    when: u is item and v is counter
    templates:
      - {name: on the slab, kind: position, D: 0.0, d: "overhang(u.footprint, v.top(slab))"}
      - {name: on the round top, kind: position, D: 0.0, d: "overhang(u.footprint, v.top(round))"}
      - {name: on the counter, kind: position, D: 0.0, d: "overhang(u.footprint, v.boundary)"}
      - {name: by the bend, kind: position, D: 0.0, d: "overhang(u.footprint, v.side(bend))"}
  status: {self: true}
"""


# The zoo in an L-shaped room (an outline with its north-east corner cut away, its bounding box off the
# origin), with placement templates that read the outline's walls, named walls and points.
LROOM = ZOO.replace("venue: zoo\nroom: {size: [6.0, 6.0]}",
                    "venue: lroom\nroom: {outline: [[-3, -3], [3.5, -3], [3.5, 0.5], [1, 0.5], [1, 3], [-3, 3]]}") + """
placement:
  - name: about the room
    templates:
      - {name: in the L, kind: position, D: 0.0, d: "overhang(u.footprint, room)"}
      - {name: boundary in the L, kind: position, D: 0.0, d: "overhang(u.boundary, room)"}
      - {name: north, kind: position, D: 0.2, d: "dist(u.position, north_wall) + dist(u.footprint, east_wall)"}
      - name: off the west wall at y = 1
        kind: position
        D: 0.0
        d: "abs(dist(u.footprint, west_wall) - 0.9) + abs(y(u.position) - 1)"
      - name: a point
        kind: position
        D: 0.5
        d: "dist(u.position, point(-1.5, 1)) + dist(point(2, -1, 0.5), u.footprint)"
      - {name: coordinates, kind: position, D: 1.0, d: "abs(x(u.position) - 0.5 * y(u.position)) + z(point(0, 0, 1))"}
      - {name: to walls, kind: position, D: 0.0, d: "dist3(u.position, nearest(walls, point(x(u.position), 1)))"}
      - {name: face the corner, kind: orientation, s: "dot(u.forward, dir(u.position, point(1, 0.5)))"}
      - {name: away from the wall, kind: orientation, s: "dot(u.forward, -normal(walls, u.position))"}
"""


def _zoo_keyframes() -> list[KeyframeDescription]:
    nodes = [("r1", "robot"), ("r2", "robot"), ("counter", "counter"), ("stool", "stool"), ("cup", "cup")]
    return [
        KeyframeDescription.build(nodes, [("r1", "counter", "probe"), ("r2", "stool", "visit"),
                                          ("r2", "cup", "carry"), ("r1", "r1", "status"), ("cup", "counter", "rest")]),
        KeyframeDescription.build(nodes, [("r2", "counter", "probe"), ("r1", "stool", "visit"),
                                          ("r1", "cup", "carry"), ("r1", "counter", "probe")]),
    ]


@cache
def _specs() -> dict:
    return {spec.venue: spec for spec in (load_spec(path) for path in sorted((ROOT / "specs").glob("*.yaml")))}


def _examples() -> list[str]:
    names = []
    for path in sorted((ROOT / "examples").glob("*.json")):
        try:
            venue = read_snippet(path).venue
        except Exception:  # a file another part of the project owns; its own tests report it
            continue
        if venue in _specs():
            names.append(path.name)
    return names


@cache
def _compiled(name: str) -> CompiledConstraints:
    if name == "zoo":
        return compile_constraints(parse_spec(ZOO, "zoo.yaml"), _zoo_keyframes())
    if name == "lroom":
        return compile_constraints(parse_spec(LROOM, "lroom.yaml"), _zoo_keyframes())
    snippet = read_snippet(ROOT / "examples" / name)
    return compile_constraints(_specs()[snippet.venue], snippet.keyframes)


@cache
def _evaluator(name: str) -> ReferenceEvaluator:
    return ReferenceEvaluator(_compiled(name))


CASES = ["zoo", "lroom", *_examples()]


def _states(compiled: CompiledConstraints, seed: int, layout: str, batch: int) -> np.ndarray:
    """Random states: spread over the room, clustered within a metre or within 35 cm, snapped to a
    coarse grid (exact ties at corners and symmetric positions), or all at one point."""
    rng = np.random.default_rng(seed)
    state = compiled.zero_state(batch)
    shape = state.shape[:3]
    width, depth = compiled.spec.room_size
    if layout == "room":
        state[..., 0] = rng.uniform(-width / 2, width / 2, shape)
        state[..., 1] = rng.uniform(-depth / 2, depth / 2, shape)
    elif layout in ("cluster", "grid", "near"):
        spread = 0.35 if layout == "near" else 1.0  # near: often inside one another's shapes
        state[..., 0] = rng.uniform(-spread, spread, shape)
        state[..., 1] = rng.uniform(-spread, spread, shape)
    state[..., 2] = rng.uniform(0.0, 1.2, shape)
    state[..., 3] = rng.uniform(-2 * np.pi, 2 * np.pi, shape)
    state[..., 4] = rng.uniform(-np.pi / 2, np.pi / 2, shape)
    if layout == "grid":
        state[..., :3] = np.round(state[..., :3] / 0.1) * 0.1
        state[..., 3:] = np.round(state[..., 3:] / (np.pi / 4)) * (np.pi / 4)
    return state


def _vectorised(compiled: CompiledConstraints, state: np.ndarray, lam, how: str) -> np.ndarray:
    if how == "batch":
        source = StateBatch(state)
    elif how == "strided":  # not C-contiguous: the groups take their gather-by-index path
        source = np.asfortranarray(state)
    else:
        source = state
    return np.concatenate([group.costs(source, lam) for group in compiled.groups], axis=1)


@pytest.mark.parametrize("name", CASES)
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1), layout=st.sampled_from(["room", "cluster", "near", "grid", "point"]),
       lam=st.one_of(st.none(), st.floats(1.0, 2.0)), how=st.sampled_from(["state", "batch", "strided"]))
def test_vectorised_costs_equal_the_reference(name, seed, layout, lam, how):
    compiled = _compiled(name)
    state = _states(compiled, seed, layout, batch=6)
    vectorised = _vectorised(compiled, state, lam, how)
    evaluator = _evaluator(name)
    reference = np.array([evaluator.costs(s, lam) for s in state])
    assert vectorised.shape == reference.shape == (len(state), len(compiled.constraints))
    assert np.all(np.isfinite(reference))
    worst = np.unravel_index(np.argmax(np.abs(vectorised - reference)), vectorised.shape)
    assert np.allclose(vectorised, reference, rtol=0.0, atol=TOLERANCE), (
        f"{compiled.constraints[worst[1]]}: vectorised {vectorised[worst]!r}, reference {reference[worst]!r}")


@pytest.mark.parametrize("name", CASES)
def test_total_cost_and_report_match_the_reference(name):
    compiled = _compiled(name)
    state = _states(compiled, 7, "cluster", batch=4)
    weights = np.array([group.template.weight for group in compiled.groups for _ in group.instances])
    reference = np.array([reference_costs(compiled, s) for s in state])
    assert np.allclose(compiled.cost(state), reference @ weights, rtol=0.0, atol=1e-8)
    report = compiled.report(state[0])
    assert [row[0] for row in report] == compiled.constraints
    assert np.allclose([row[1] for row in report], reference[0], rtol=0.0, atol=TOLERANCE)


@given(values=st.lists(st.floats(-4.0, 4.0), min_size=5, max_size=5),
       depth=st.floats(0.2, 3.0), width=st.floats(0.2, 3.0))
@settings(max_examples=60, deadline=None)
def test_reference_box_geometry_by_hand(values, depth, width):
    """The oracle itself, against closed forms for an axis-aligned box posed at the origin."""
    box = place(reference_closed(Footprint("box", size=(depth, width)), 0.0), ReferencePose(0, 0, 0, 0, 0))
    qx, qy = values[0], values[1]
    outside_x, outside_y = max(abs(qx) - depth / 2, 0.0), max(abs(qy) - width / 2, 0.0)
    expected = math.hypot(outside_x, outside_y)
    assert math.isclose(distance_to_shape((qx, qy, 0.0), box), expected, abs_tol=1e-12)
    px, py, pz = nearest(box, (qx, qy, 5.0))
    on_boundary = math.isclose(abs(px), depth / 2, abs_tol=1e-12) or math.isclose(abs(py), width / 2, abs_tol=1e-12)
    assert on_boundary and pz == 0.0
    if expected > 1e-6:  # outside: the nearest point is the clamp of q onto the box
        assert math.isclose(px, min(max(qx, -depth / 2), depth / 2), abs_tol=1e-12)
        assert math.isclose(py, min(max(qy, -width / 2), width / 2), abs_tol=1e-12)
    nx, ny, nz = normal(box, (qx, qy, 0.0))
    assert nz == 0.0 and math.isclose(math.hypot(nx, ny), 1.0)
    if expected > 1e-6:  # outside: from the nearest point to q, the side's normal or a corner's direction
        assert math.isclose(nx, (qx - px) / expected, abs_tol=1e-9) and math.isclose(ny, (qy - py) / expected,
                                                                                     abs_tol=1e-9)
    elif min(depth / 2 - abs(qx), width / 2 - abs(qy)) > 1e-6:  # inside: the nearest side's normal
        assert nx == 0.0 or ny == 0.0 or abs(abs(nx) - abs(ny)) < 1e-9  # (the bisector where two are as near)


def test_a_corner_is_faced_as_a_corner():
    """Beyond a box's corner the normal is the direction from the corner to the point, in both evaluators:
    on the diagonal the bisector, and turning continuously from one side's normal to the other's, where
    the first of two equally near sides used to win."""
    compiled = _compiled("zoo")
    cup = compiled.spec.categories["cup"]
    box = place(reference_local_shape(cup.footprint), ReferencePose(0, 0, 0, 0, 0))
    corner = (0.05, 0.04)
    diagonal = (math.sqrt(0.5), math.sqrt(0.5))
    for step in (0.01, 0.3, 1.7):
        assert normal(box, (corner[0] + step, corner[1] + step, 0.0))[:2] == pytest.approx(diagonal)
    turning = [normal(box, (corner[0] + 0.2 * math.cos(a), corner[1] + 0.2 * math.sin(a), 0.0))[:2]
               for a in np.linspace(0.0, math.pi / 2, 9)]
    assert turning == [pytest.approx((math.cos(a), math.sin(a))) for a in np.linspace(0.0, math.pi / 2, 9)]
    assert normal(box, (*corner, 0.0))[:2] == pytest.approx(diagonal)  # on the corner itself
    assert normal(box, (0.0, 0.0, 0.0))[:2] == pytest.approx((0.0, 1.0))  # inside, nearer the left side
    # the same in the vectorised geometry
    from constraints import geometry as geo
    from constraints.evaluate import local_shape
    shape = geo.pose_shape(local_shape(cup.footprint), np.zeros((1, 4, 5)))
    points = np.array([[[corner[0] + s, corner[1] + s, 0.0] for s in (0.01, 0.3, 1.7)] + [[*corner, 0.0]]])
    assert np.allclose(geo.normal(shape, points)[..., :2], [[diagonal] * 4])


@given(x=st.floats(-0.6, 0.6), y=st.floats(-0.6, 0.6), r=st.floats(0.01, 0.3), yaw=st.floats(-4.0, 4.0))
@settings(max_examples=60, deadline=None)
def test_overhang_is_zero_exactly_when_the_footprint_is_inside(x, y, r, yaw):
    """overhang(circle, box): 0 when the disc lies in the box, else how far its farthest point is from it."""
    from constraints.reference import overhang
    top = place(reference_closed(Footprint("box", size=(0.8, 1.2)), 0.75), ReferencePose(0, 0, 0, 0, 0))
    disc = place(reference_closed(Footprint("circle", radius=r), 0.0), ReferencePose(x, y, 0.75, yaw, 0))
    gx, gy = abs(x) - 0.4, abs(y) - 0.6
    farthest = math.hypot(max(gx, 0.0), max(gy, 0.0)) + min(max(gx, gy), 0.0) + r  # centre's signed distance + r
    assert math.isclose(overhang(top, disc), max(farthest, 0.0), abs_tol=1e-12)
    assert (overhang(top, disc) == 0.0) == (max(gx, gy) <= -r)
    plate = place(reference_closed(Footprint("box", size=(2 * r, r)), 0.0), ReferencePose(x, y, 0.75, yaw, 0))
    corners = [(x + dx * math.cos(yaw) - dy * math.sin(yaw), y + dx * math.sin(yaw) + dy * math.cos(yaw))
               for dx in (-r, r) for dy in (-r / 2, r / 2)]
    beyond = max(math.hypot(max(abs(px) - 0.4, 0.0), max(abs(py) - 0.6, 0.0)) for px, py in corners)
    assert math.isclose(overhang(top, plate), beyond, abs_tol=1e-12)


def test_reference_arithmetic_gives_ieee_results():
    """Where numpy would give inf or nan, the oracle (the declarations' scalar forms) does too, instead of raising."""
    from constraints import reference as ref
    divide, power = OPERATORS["/"].scalar, OPERATORS["^"].scalar
    log, sqrt, exp, smallest = (FUNCTIONS[name].scalar for name in ("log", "sqrt", "exp", "min"))
    assert divide(1.0, 0.0) == math.inf and divide(-1.0, 0.0) == -math.inf
    assert math.isnan(divide(0.0, 0.0))
    assert log(0.0) == -math.inf and math.isnan(log(-1.0)) and math.isnan(sqrt(-1.0))
    assert exp(1e6) == math.inf and math.isnan(power(-8.0, 1 / 3)) and power(0.0, -1.0) == math.inf
    assert math.isnan(smallest(1.0, math.nan)) and math.isnan(ref.position_cost(math.nan, 0.4, 1.0))
    assert ref.position_cost(0.3, 0.4, 1.0) == 0.0 and ref.orientation_cost(5.0) == 0.0


@given(seed=st.integers(0, 2 ** 32 - 1))
@settings(max_examples=15, deadline=None)
def test_public_geometry_functions_match_the_reference(seed):
    """The trailing-axis functions of constraints.geometry, for every zoo shape, against the oracle."""
    from constraints import geometry as geo
    from constraints.evaluate import local_shape
    rng = np.random.default_rng(seed)
    spec = _compiled("zoo").spec
    poses = np.concatenate([rng.uniform(-1, 1, (2, 3, 3)), rng.uniform(-4, 4, (2, 3, 2))], axis=-1)
    points = rng.uniform(-1.5, 1.5, (2, 3, 3))
    for category, name, label in [("counter", "boundary", None), ("counter", "side", "bend"),
                                  ("counter", "side", "west"), ("counter", "top", "round"), ("counter", "top", "slab"),
                                  ("stool", "boundary", None), ("cup", "boundary", None)]:
        outline = ATTRIBUTES[name].of(spec.categories[category], label)
        posed = geo.pose_shape(local_shape(outline), poses)
        got = {"nearest": geo.nearest(posed, points), "normal": geo.normal(posed, points),
               "dist": geo.dist_to_shape(points, posed)}
        for b in range(2):
            for m in range(3):
                world = place(reference_local_shape(outline), ReferencePose(*poses[b, m]))
                q = tuple(points[b, m])
                assert np.allclose(got["nearest"][b, m], nearest(world, q), atol=1e-12)
                assert np.allclose(got["normal"][b, m], normal(world, q), atol=1e-12)
                assert math.isclose(got["dist"][b, m], distance_to_shape(q, world), abs_tol=1e-12)
                if world.centre is None:  # the posed vertices and normals, in the world
                    segments = np.array(world.segments)
                    assert np.allclose(posed.a[b, m], segments[:, :2]) and np.allclose(posed.b[b, m], segments[:, 2:4])
                    assert np.allclose(posed.normals[b, m], segments[:, 4:])
                else:
                    assert np.allclose(posed.centre[b, m], world.centre)
    heads = geo.anchor_point(spec.categories["robot"].head, poses)
    assert np.allclose(heads[..., :2], poses[..., :2] + 0.05 * np.stack([np.cos(poses[..., 3]),
                                                                         np.sin(poses[..., 3])], axis=-1))
    delta = (points - poses[..., :3])[..., :2]
    assert np.allclose(geo.direction(poses[..., :3], points)[..., :2],
                       delta / np.linalg.norm(delta, axis=-1, keepdims=True))
