"""A scalar reference evaluator: one state, one constraint instance at a time, in plain Python.

This is an oracle for the vectorised closures of :mod:`constraints.evaluate` and
:mod:`constraints.geometry`. It evaluates each function, operator and attribute by the *scalar* form
its declaration in :mod:`dsl.signatures` carries, written from the meaning of the spec language with
the ``math`` module only, and the shapes (the geometry of :mod:`dsl.geometry`) with the plain-Python
polygon code below, so that an agreement with the vectorised forms is evidence that both are right,
and a disagreement names the instance to look at.

Values are Python floats (scalars), 3-tuples (points and vectors) and :class:`WorldShape` (a
boundary, side or top surface placed in the world). Arithmetic follows IEEE rules as numpy does: a
division by zero gives an infinity, ``log(0)`` gives ``-inf``, ``sqrt(-1)`` gives ``nan``; no
exception escapes for a value.

Examples
--------
>>> from constraints.compiler import compile_constraints
>>> from dsl.spec import load_spec
>>> from snippet.model import KeyframeDescription
>>> spec = load_spec("specs/restaurant.yaml")
>>> frame = KeyframeDescription.build([("w", "waiter"), ("t", "table")], [("w", "t", "on the side of")])
>>> compiled = compile_constraints(spec, [frame])
>>> state = compiled.zero_state(1)[0]
>>> state[0, 0, :2] = 1.0, 0.0                       # the waiter 0.6 m in front of the table's front side
>>> [round(c, 6) for c in reference_costs(compiled, state)]   # position (Eq. 6), orientation (Eq. 7)
[0.181269, 1.0]
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache

from dsl import ast
from dsl.geometry import Footprint, Room, Side, Surface, Walls
from dsl.signatures import ATTRIBUTES, CONSTANTS, EPS, FUNCTIONS, NAMES, NAN, NEGATION, OPERATORS, SHAPE
from dsl.spec import Category

TIE = 1e-12  # squared distances (m^2) this close to the smallest count as a tie: the first segment wins
SIDE = 1e-9  # the cosine beyond which a point counts as off a segment's outer side (see normal)

Vector = tuple[float, float, float]


@dataclass(frozen=True)
class Pose:
    """One instance's row of a state: position, body (or object) yaw, head yaw relative to the body."""

    x: float
    y: float
    z: float
    yaw: float
    head: float

    def to_world(self, local_x: float, local_y: float) -> tuple[float, float]:
        """A point of the instance's local frame (+x forward, +y left) in the world plane."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.x + c * local_x - s * local_y, self.y + s * local_x + c * local_y


@dataclass(frozen=True)
class WorldShape:
    """A shape placed in the world.

    ``segments`` holds ``(ax, ay, bx, by, nx, ny)`` per segment (start, end, outward unit normal);
    a circle has ``centre`` and ``radius`` instead. ``closed`` shapes have an inside (distance 0).
    """

    closed: bool
    z: float
    segments: tuple[tuple[float, float, float, float, float, float], ...] = ()
    centre: tuple[float, float] | None = None
    radius: float = 0.0

    # the queries the language's scalar forms ask of a shape (dsl.signatures)

    def distance(self, point: Vector) -> float:
        """See :func:`distance_to_shape`."""
        return distance_to_shape(point, self)

    def nearest(self, point: Vector) -> Vector:
        """See :func:`nearest`."""
        return nearest(self, point)

    def normal(self, point: Vector) -> Vector:
        """See :func:`normal`."""
        return normal(self, point)

    def overhang(self, inner: WorldShape) -> float:
        """See :func:`overhang`: how far ``inner`` reaches outside this shape."""
        return overhang(self, inner)

    def shape_distance(self, other: WorldShape) -> float:
        """See :func:`shape_distance`: the planar distance between ``other`` and this shape."""
        return shape_distance(other, self)


# -- local shapes, as the spec declares them -----------------------------------------------------------


@dataclass(frozen=True)
class _LocalShape:
    closed: bool
    height: float
    points: tuple[tuple[float, float], ...] = ()  # polygon vertices (closed) or polyline points (open)
    centre: tuple[float, float] | None = None
    radius: float = 0.0
    inside: tuple[float, float] = (0.0, 0.0)  # for open polylines: the point their normals turn from
    pieces: tuple = ()  # separate segments with their own outward normals, ((ax, ay, bx, by, nx, ny), ...): walls

    def posed(self, pose: Pose) -> WorldShape:
        """This shape placed by ``pose`` (see :func:`place`)."""
        return place(self, pose)


def _closed(footprint: Footprint, height: float) -> _LocalShape:
    vertices = footprint.polygon()  # counter-clockwise
    if vertices is None:
        return _LocalShape(True, height, centre=tuple(footprint.offset), radius=float(footprint.radius))
    return _LocalShape(True, height, tuple(vertices))


@cache
def local_shape(outline: Footprint | Surface | Side | Walls) -> _LocalShape:
    """The local shape made of a shape attribute's spec data (see :class:`dsl.signatures.Attribute`)."""
    if isinstance(outline, Walls):
        pieces = zip(outline.segments, outline.normals, strict=True)
        return _LocalShape(False, 0.0, pieces=tuple((a[0], a[1], b[0], b[1], n[0], n[1]) for (a, b), n in pieces))
    if isinstance(outline, Side):
        return _LocalShape(False, 0.0, tuple(outline.points), inside=tuple(outline.footprint.centroid()))
    if isinstance(outline, Surface):
        return _closed(outline.footprint, outline.height)
    return _closed(outline, 0.0)


def _right_normal(ax: float, ay: float, bx: float, by: float) -> tuple[float, float]:
    """The unit vector a quarter turn clockwise from a -> b (outward for a counter-clockwise polygon)."""
    ex, ey = bx - ax, by - ay
    length = math.hypot(ex, ey)
    if length <= EPS:
        return 0.0, 0.0
    return ey / length, -ex / length


def place(local: _LocalShape, pose: Pose) -> WorldShape:
    """The shape of an instance posed by ``pose``."""
    z = pose.z + local.height
    if local.centre is not None:
        return WorldShape(True, z, centre=pose.to_world(*local.centre), radius=local.radius)
    if local.pieces:
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        return WorldShape(False, z, tuple((*pose.to_world(ax, ay), *pose.to_world(bx, by), c * nx - s * ny,
                                           s * nx + c * ny) for ax, ay, bx, by, nx, ny in local.pieces))
    world = [pose.to_world(px, py) for px, py in local.points]
    if local.closed:
        pairs = list(zip(world, world[1:] + world[:1], strict=True))
        segments = tuple((ax, ay, bx, by, *_right_normal(ax, ay, bx, by)) for (ax, ay), (bx, by) in pairs)
        return WorldShape(True, z, segments)
    # an open polyline (a named side): each normal points away from the footprint's centre, decided in
    # the local frame where the spec wrote the side
    segments = []
    ix, iy = local.inside
    for (lax, lay), (lbx, lby), (ax, ay), (bx, by) in zip(local.points, local.points[1:], world, world[1:],
                                                          strict=False):
        nx, ny = _right_normal(ax, ay, bx, by)
        local_nx, local_ny = _right_normal(lax, lay, lbx, lby)
        if local_nx * ((lax + lbx) / 2 - ix) + local_ny * ((lay + lby) / 2 - iy) < 0:
            nx, ny = -nx, -ny
        segments.append((ax, ay, bx, by, nx, ny))
    return WorldShape(False, z, tuple(segments))


# -- geometry on world shapes --------------------------------------------------------------------------


def _closest_on_segments(shape: WorldShape, qx: float, qy: float):
    """(squared distance, nearest x, nearest y, segment) over the segments; ties go to the first segment."""
    candidates = []
    for i, (ax, ay, bx, by, _, _) in enumerate(shape.segments):
        ex, ey = bx - ax, by - ay
        t = ((qx - ax) * ex + (qy - ay) * ey) / max(ex * ex + ey * ey, EPS)
        t = min(max(t, 0.0), 1.0)
        px, py = ax + t * ex, ay + t * ey
        candidates.append(((qx - px) ** 2 + (qy - py) ** 2, px, py, i))
    smallest = min(c[0] for c in candidates)
    return next(c for c in candidates if c[0] <= smallest + TIE)


def _inside(shape: WorldShape, qx: float, qy: float) -> bool:
    """Even-odd rule: a ray from q towards +x crosses the boundary an odd number of times."""
    if shape.centre is not None:
        cx, cy = shape.centre
        return (qx - cx) ** 2 + (qy - cy) ** 2 <= shape.radius ** 2
    crossings = 0
    for ax, ay, bx, by, _, _ in shape.segments:
        if (ay > qy) != (by > qy):
            x_cross = ax + (qy - ay) * (bx - ax) / (by - ay)
            if qx < x_cross:
                crossings += 1
    return crossings % 2 == 1


def _circle_direction(shape: WorldShape, qx: float, qy: float) -> tuple[float, float]:
    """Unit direction from a circle's centre to q; +x when q is at the centre."""
    dx, dy = qx - shape.centre[0], qy - shape.centre[1]
    length = math.hypot(dx, dy)
    if length <= EPS:
        return 1.0, 0.0
    return dx / length, dy / length


def nearest(shape: WorldShape, point: Vector) -> Vector:
    """The point of the shape's boundary nearest to ``point`` in the plane, at the shape's height."""
    qx, qy = point[0], point[1]
    if shape.centre is not None:
        ux, uy = _circle_direction(shape, qx, qy)
        return shape.centre[0] + shape.radius * ux, shape.centre[1] + shape.radius * uy, shape.z
    _, px, py, _ = _closest_on_segments(shape, qx, qy)
    return px, py, shape.z


def normal(shape: WorldShape, point: Vector) -> Vector:
    """The outward unit normal of the boundary where it is nearest to ``point`` (horizontal).

    Beyond the nearest segment's outer side: the unit vector from the nearest boundary point to the point
    (at a corner, between the two sides' normals). Elsewhere: the nearest segment's normal, or the
    bisector of the normals of the segments equally near.
    """
    qx, qy = point[0], point[1]
    if shape.centre is not None:
        ux, uy = _circle_direction(shape, qx, qy)
        return ux, uy, 0.0
    d2s = [_closest_on_segment(segment, qx, qy)[0] for segment in shape.segments]
    smallest = min(d2s)
    tied = [i for i, d2 in enumerate(d2s) if d2 <= smallest + TIE]
    nx = sum(shape.segments[i][4] for i in tied)
    ny = sum(shape.segments[i][5] for i in tied)
    length = math.hypot(nx, ny)
    if length <= EPS:  # opposite sides cancel: the first one's
        nx, ny = shape.segments[tied[0]][4], shape.segments[tied[0]][5]
    else:
        nx, ny = nx / length, ny / length
    _, px, py = _closest_on_segment(shape.segments[tied[0]], qx, qy)
    rx, ry = qx - px, qy - py
    distance = math.hypot(rx, ry)
    if distance > EPS and rx * nx + ry * ny > SIDE * distance and abs(rx * ny - ry * nx) > SIDE * distance:
        return rx / distance, ry / distance, 0.0
    return nx, ny, 0.0


def _closest_on_segment(segment, qx: float, qy: float) -> tuple[float, float, float]:
    """(squared distance, nearest x, nearest y) from q to one segment."""
    ax, ay, bx, by = segment[:4]
    ex, ey = bx - ax, by - ay
    t = min(max(((qx - ax) * ex + (qy - ay) * ey) / max(ex * ex + ey * ey, EPS), 0.0), 1.0)
    px, py = ax + t * ex, ay + t * ey
    return (qx - px) ** 2 + (qy - py) ** 2, px, py


def overhang(outer: WorldShape, inner: WorldShape) -> float:
    """How far ``inner`` reaches outside the closed shape ``outer`` in the plane (0 when inside): for a
    circle, its radius plus its centre's signed distance to the boundary (negative inside); for a polygon
    or polyline, the distance of its farthest vertex."""
    if inner.centre is not None:
        cx, cy = inner.centre
        if outer.centre is not None:
            reach = math.hypot(cx - outer.centre[0], cy - outer.centre[1]) - outer.radius
        else:
            reach = math.sqrt(_closest_on_segments(outer, cx, cy)[0])
            if outer.closed and _inside(outer, cx, cy):
                reach = -reach
        return max(reach + inner.radius, 0.0)
    points = [(ax, ay) for ax, ay, *_ in inner.segments]
    if not inner.closed:
        points.append(inner.segments[-1][2:4])
    worst = max(distance_to_shape((x, y, 0.0), outer) for x, y in points)
    if inner.closed and outer.closed and outer.centre is None:
        # the corners where the outer polygon turns inwards (counter-clockwise: the next edge turns right),
        # each as deep as it lies inside the inner polygon
        for i, (ax, ay, bx, by, _, _) in enumerate(outer.segments):
            px, py = outer.segments[i - 1][0], outer.segments[i - 1][1]
            if (ax - px) * (by - ay) - (ay - py) * (bx - ax) < -EPS and _inside(inner, ax, ay):
                worst = max(worst, math.sqrt(_closest_on_segments(inner, ax, ay)[0]))
    return worst


def shape_distance(first: WorldShape, second: WorldShape) -> float:
    """The planar distance between two shapes: 0 where they touch, cross, or one lies inside the other (a
    closed one); else the least distance between any point of one and the other."""
    for shape, other in ((first, second), (second, first)):
        if shape.centre is not None:
            return max(distance_to_shape((*shape.centre, 0.0), other) - shape.radius, 0.0)
    best = math.inf
    for shape, other in ((first, second), (second, first)):
        for ax, ay, bx, by, _, _ in shape.segments:
            best = min(best, distance_to_shape((ax, ay, 0.0), other), distance_to_shape((bx, by, 0.0), other))
    for p in first.segments:
        for q in second.segments:
            if _segments_cross(p[:4], q[:4]):
                return 0.0
    return best


def _segments_cross(p, q) -> bool:
    """Whether two segments cross at a point inside both."""
    def side(ox, oy, ax, ay, bx, by):
        return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox)
    return (side(q[0], q[1], q[2], q[3], p[0], p[1]) * side(q[0], q[1], q[2], q[3], p[2], p[3]) < 0
            and side(p[0], p[1], p[2], p[3], q[0], q[1]) * side(p[0], p[1], p[2], p[3], q[2], q[3]) < 0)


def distance_to_shape(point: Vector, shape: WorldShape) -> float:
    """Planar distance from a point to a shape: 0 inside a closed shape, else to its boundary."""
    qx, qy = point[0], point[1]
    if shape.centre is not None:
        return max(math.hypot(qx - shape.centre[0], qy - shape.centre[1]) - shape.radius, 0.0)
    if shape.closed and _inside(shape, qx, qy):
        return 0.0
    return math.sqrt(_closest_on_segments(shape, qx, qy)[0])


# -- expressions -----------------------------------------------------------------------------------------

ScalarClosure = Callable[[Pose, Pose], object]


def _attribute(node: ast.Attr, category: Category) -> ScalarClosure:
    attribute = ATTRIBUTES[node.name]
    form = attribute.scalar
    data = None if attribute.of is None else attribute.of(category, node.label)
    if attribute.type == SHAPE:
        data = local_shape(data)
    if node.target.name == "u":
        return lambda u, v: form(u, data)
    return lambda u, v: form(v, data)


def scalar_expression(node: ast.Node, u: Category | None, v: Category | None,
                      room: Room | None = None) -> ScalarClosure:
    """Turn a checked expression into ``fn(u_pose, v_pose)`` over single :class:`Pose` values; ``room`` is
    the spec's room, which the names ``room`` and ``walls`` stand for."""
    categories = {"u": u, "v": v}

    def build(n: ast.Node) -> ScalarClosure:
        if isinstance(n, ast.Number):
            value = float(n.value)
            return lambda a, b: value
        if isinstance(n, ast.Name) and n.name in NAMES:
            shape = place(local_shape(NAMES[n.name].of(room)), Pose(0.0, 0.0, 0.0, 0.0, 0.0))
            return lambda a, b: shape
        if isinstance(n, ast.Name):
            value = float(CONSTANTS[n.name])
            return lambda a, b: value
        if isinstance(n, ast.Attr):
            return _attribute(n, categories[n.target.name])
        if isinstance(n, ast.Call):
            function = FUNCTIONS[n.function].scalar
            arguments = [build(a) for a in n.args]
            return lambda a, b: function(*[argument(a, b) for argument in arguments])
        if isinstance(n, ast.Neg):
            negate, operand = NEGATION.scalar, build(n.operand)
            return lambda a, b: negate(operand(a, b))
        if isinstance(n, ast.BinOp):
            operator = OPERATORS[n.op].scalar
            left, right = build(n.left), build(n.right)
            return lambda a, b: operator(left(a, b), right(a, b))
        raise TypeError(f"not a cost expression: {n!r}")

    return build(node)


# -- costs -------------------------------------------------------------------------------------------------


def position_cost(d: float, D: float, lam: float) -> float:
    """Eq. 6, ``C_p = max(1 - exp(λD - d), 0)``: zero within λD, then ``-expm1(λD - d)``."""
    if math.isnan(d):
        return NAN
    excess = lam * D - d
    return 0.0 if excess >= 0.0 else -math.expm1(excess)


def separation_cost(d: float, D: float, lam: float) -> float:
    """Eq. 6 turned round (``at least: true``), ``C_p = max(1 - exp(d - D/λ), 0)``: zero from D/λ on."""
    if math.isnan(d):
        return NAN
    shortfall = d - D / lam
    return 0.0 if shortfall >= 0.0 else -math.expm1(shortfall)


def orientation_cost(s: float) -> float:
    """Eq. 7, ``C_o = (1 - s) / 2`` with s limited to [-1, 1]."""
    return (1.0 - FUNCTIONS["clip"].scalar(s, -1.0, 1.0)) / 2.0


class ReferenceEvaluator:
    """Every constraint of a compiled snippet, evaluated one state and one instance at a time."""

    def __init__(self, compiled):
        index = {node_id: i for i, node_id in enumerate(compiled.instances)}
        self.rows: list[tuple[int, int, int, ScalarClosure, str, float, float, int]] = []  # ..., v's keyframe
        for group in compiled.groups:
            template = group.template
            fn = scalar_expression(group.expression, group.u_category, group.v_category, compiled.spec.room)
            if template.D_expr is not None:
                D = float(scalar_expression(template.D_expr, group.u_category, group.v_category)(None, None))
            else:
                D = float(template.D)
            for instance in group.instances:
                kind = "separation" if template.kind == "position" and template.at_least else template.kind
                self.rows.append((instance.frame, index[instance.u], index[instance.v], fn, kind, D,
                                  float(template.lam), instance.frame_of_v))

    def values(self, state) -> list[float]:
        """d(u, v) or s(u, v) of every constraint for one state ``(F, N, 5)``."""
        rows = state.tolist() if hasattr(state, "tolist") else state
        poses: dict[tuple[int, int], Pose] = {}

        def pose(frame: int, i: int) -> Pose:
            key = (frame, i)
            if key not in poses:
                poses[key] = Pose(*map(float, rows[frame][i][:5]))
            return poses[key]

        return [float(fn(pose(frame, u), pose(v_frame, v))) for frame, u, v, fn, _, _, _, v_frame in self.rows]

    def costs(self, state, lam: float | None = None) -> list[float]:
        """Unweighted cost of every constraint (Eq. 6 or Eq. 7) for one state ``(F, N, 5)``."""
        out = []
        for value, (_, _, _, _, kind, D, template_lam, _) in zip(self.values(state), self.rows, strict=True):
            if kind == "position":
                out.append(position_cost(value, D, template_lam if lam is None else lam))
            elif kind == "separation":
                out.append(separation_cost(value, D, template_lam if lam is None else lam))
            else:
                out.append(orientation_cost(value))
        return out


def reference_costs(compiled, state: Sequence, lam: float | None = None) -> list[float]:
    """Per-constraint costs of one state ``(F, N, 5)``, in the order of ``compiled.constraints``."""
    return ReferenceEvaluator(compiled).costs(state, lam)
