"""The expression language, each function, operator and attribute declared once.

Types: ``scalar``, ``point`` (a 3D position), ``vector`` (a 3D direction), ``shape`` (a boundary,
side or surface of an instance). Position-dependent values are *dynamic*; ``radius``, ``height`` and
numbers are *static* and may appear in a template's target distance ``D``.

Every entry of :data:`FUNCTIONS`, :data:`OPERATORS` (and :data:`NEGATION`) and :data:`ATTRIBUTES` is
one declaration, a :class:`Function`, :class:`Operator` or :class:`Attribute`, that carries all there
is to know about it: its type signatures and help text, read by the type checker (:mod:`dsl.spec`);
its *vectorised* form, read by the batch compiler (:mod:`constraints.evaluate`); its *scalar* form,
read by the reference evaluator (:mod:`constraints.reference`); and, for an attribute, what it depends
on (the pose columns it reads, the category data it needs), read by the dependency analysis
(:mod:`constraints.analysis`). No other table lists them; docs/spec-language.md describes them, and
a test checks that it names every one.

The two forms compute the same values by two independent routes:

- the vectorised form works on batches: a scalar is a ``(B, M)`` array or a float, a point or vector a
  tuple of three such (a coordinate that is exactly ``0.0`` stays the float and drops out of the
  arithmetic), with numpy and the planar primitives of :mod:`dsl.planar`;
- the scalar form works on one state in plain Python with the ``math`` module: floats, 3-tuples, and
  IEEE results where Python would raise (a division by zero gives an infinity, ``log(0)`` gives
  ``-inf``, ``sqrt(-1)`` gives ``nan``).

Shapes are where the two evaluators differ in representation, so the forms reach them through a small
interface. An attribute of type ``shape`` declares, through ``of``, the spec data its shape is made of
(a :class:`~dsl.geometry.Footprint`, a :class:`~dsl.geometry.Surface` or a :class:`~dsl.geometry.Side`);
each evaluator turns that once into its own local shape, whose ``posed(pose)`` places it. A posed batch
shape answers ``distance_xy(qx, qy)``, ``nearest_xy(qx, qy)``, ``normal_xy(qx, qy)``,
``overhang_xy(inner)`` and has ``z`` (:class:`constraints.geometry.PosedShape`); a posed scalar shape
answers ``distance(point)``, ``nearest(point)``, ``normal(point)``, ``overhang(inner)``
(:class:`constraints.reference.WorldShape`). A batch of poses
has ``x``, ``y``, ``z``, ``cos_sin`` and ``head_cos_sin`` (:class:`constraints.geometry.Poses`); one
scalar pose has ``x``, ``y``, ``z``, ``yaw``, ``head`` and ``to_world(local_x, local_y)``
(:class:`constraints.reference.Pose`).

>>> FUNCTIONS["dist"].signatures
((('point', 'point'), 'scalar'), (('point', 'shape'), 'scalar'), (('shape', 'shape'), 'scalar'))
>>> FUNCTIONS["clip"].scalar(2.0, 0.0, 1.0), float(FUNCTIONS["clip"].batch(2.0, 0.0, 1.0))
(1.0, 1.0)
>>> ATTRIBUTES["head_forward"].reads, ATTRIBUTES["head_forward"].needs, ATTRIBUTES["radius"].static
((3, 4), 'head', True)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from dsl import planar
from dsl.geometry import Side
from snippet.state import HEAD, YAW, X, Y, Z

SCALAR, POINT, VECTOR, SHAPE = "scalar", "point", "vector", "shape"

CONSTANTS = {"pi": 3.141592653589793}

Signature = tuple[tuple[str, ...], str]  # (argument types, result type); "*" after the last type repeats it

EPS = planar.EPS  # the scalar forms' zero length, the same as the vectorised forms'
NAN = math.nan
INF = math.inf


@dataclass(frozen=True)
class Function:
    """A function of the language: ``name(args)``."""

    name: str
    signatures: tuple[Signature, ...]
    help: str
    batch: Callable  # the vectorised form: batch values in, a batch value out
    scalar: Callable  # the scalar form: plain Python values in, one out


@dataclass(frozen=True)
class Operator:
    """A binary operator (``left op right``) or the unary minus (:data:`NEGATION`)."""

    symbol: str
    signatures: tuple[Signature, ...]
    help: str
    batch: Callable
    scalar: Callable

    def result(self, *operand_types: str) -> str | None:
        """The result type for these operand types, or ``None`` when no signature fits."""
        return next((result for params, result in self.signatures if params == operand_types), None)


@dataclass(frozen=True)
class Attribute:
    """An attribute of an instance, ``u.name`` or ``u.name(label)``.

    ``of(category, label)`` is the category's data the value depends on (an anchor, a number, the
    spec data of a shape), compared by value; ``None`` when the value depends on the pose only. The
    forms take a pose (a batch of them, or one) and that data: ``batch(poses, data)``,
    ``scalar(pose, data)``; for a shape, the data is the evaluator's local shape made of ``of``'s
    result (see the module docstring).
    """

    name: str
    type: str
    help: str
    batch: Callable[[Any, Any], Any]
    scalar: Callable[[Any, Any], Any]
    reads: tuple[int, ...] = ()  # the pose columns it reads (snippet.state: X, Y, Z, YAW, HEAD)
    of: Callable[[Any, str | None], Any] | None = None
    needs: str | None = None  # what the category must have (an attribute of dsl.spec.Category)
    label: str = "no"  # "no" | "required" | "optional": whether it takes a name, u.side(front)
    label_noun: str | None = None  # what the name names, for messages ("side"); its names: getattr(category, needs)

    @property
    def static(self) -> bool:
        """Whether it reads no pose at all (may appear in ``D``)."""
        return not self.reads


def _is_zero(x) -> bool:
    return isinstance(x, float) and x == 0.0


def _is_vector(x) -> bool:
    return isinstance(x, tuple)


# -- operators ---------------------------------------------------------------------------------------------
# vectorised: a coordinate that is the constant 0.0 drops out (a forward vector's z)


def _add(x, y):
    if isinstance(x, tuple):
        return tuple(b if _is_zero(a) else a if _is_zero(b) else a + b for a, b in zip(x, y, strict=True))
    return x + y


def _subtract(x, y):
    if isinstance(x, tuple):
        return tuple(-b if _is_zero(a) else a if _is_zero(b) else a - b for a, b in zip(x, y, strict=True))
    return x - y


def _scale(x, y):
    """Scalar times vector, in either order, or scalar times scalar."""
    if isinstance(x, tuple):
        return tuple(0.0 if _is_zero(a) else a * y for a in x)
    if isinstance(y, tuple):
        return tuple(0.0 if _is_zero(b) else x * b for b in y)
    return x * y


def _divide(x, y):
    if isinstance(x, tuple):
        return tuple(0.0 if _is_zero(a) else a / y for a in x)
    return x / y


def _negate(x):
    if isinstance(x, tuple):
        return tuple(0.0 if _is_zero(a) else -a for a in x)
    return -x


# scalar: IEEE results instead of exceptions


def _scalar_add(a, b):
    if _is_vector(a):
        return a[0] + b[0], a[1] + b[1], a[2] + b[2]
    return a + b


def _scalar_subtract(a, b):
    if _is_vector(a):
        return a[0] - b[0], a[1] - b[1], a[2] - b[2]
    return a - b


def _scalar_multiply(a, b):
    if _is_vector(a):
        return a[0] * b, a[1] * b, a[2] * b
    if _is_vector(b):
        return a * b[0], a * b[1], a * b[2]
    return a * b


def _ieee_divide(a: float, b: float) -> float:
    if b == 0.0:
        if a == 0.0 or math.isnan(a):
            return NAN
        return math.copysign(INF, a) * math.copysign(1.0, b)
    return a / b


def _scalar_quotient(a, b):
    if _is_vector(a):
        return _ieee_divide(a[0], b), _ieee_divide(a[1], b), _ieee_divide(a[2], b)
    return _ieee_divide(a, b)


def _scalar_power(a: float, b: float) -> float:
    try:
        return math.pow(a, b)
    except OverflowError:
        odd = float(b).is_integer() and int(b) % 2 == 1
        return -INF if a < 0 and odd else INF
    except ValueError:  # 0 to a negative power, or a negative base to a fractional one
        return INF if a == 0.0 else NAN


def _scalar_negate(a):
    if _is_vector(a):
        return -a[0], -a[1], -a[2]
    return -a


_SS = (SCALAR, SCALAR)
OPERATORS: dict[str, Operator] = {op.symbol: op for op in (
    Operator("+", ((_SS, SCALAR), ((POINT, VECTOR), POINT), ((VECTOR, POINT), POINT), ((VECTOR, VECTOR), VECTOR)),
             "sum; a point moved by a vector", _add, _scalar_add),
    Operator("-", ((_SS, SCALAR), ((POINT, POINT), VECTOR), ((POINT, VECTOR), POINT), ((VECTOR, VECTOR), VECTOR)),
             "difference; the vector from the second point to the first", _subtract, _scalar_subtract),
    Operator("*", ((_SS, SCALAR), ((SCALAR, VECTOR), VECTOR), ((VECTOR, SCALAR), VECTOR)),
             "product; a vector scaled", _scale, _scalar_multiply),
    Operator("/", ((_SS, SCALAR), ((VECTOR, SCALAR), VECTOR)), "quotient; a vector scaled by 1 / x",
             _divide, _scalar_quotient),
    Operator("^", ((_SS, SCALAR),), "power", np.power, _scalar_power),
)}

NEGATION = Operator("-", (((SCALAR,), SCALAR), ((VECTOR,), VECTOR)), "negation of a scalar or a vector",
                    _negate, _scalar_negate)


# -- functions ---------------------------------------------------------------------------------------------


def _dist(a, b):
    if isinstance(b, tuple):
        return planar.planar_length(a[0] - b[0], a[1] - b[1])
    if not isinstance(a, tuple):  # two shapes
        return b.shape_distance_xy(a)
    return b.distance_xy(a[0], a[1])


def _scalar_dist(a, b) -> float:
    if _is_vector(b):
        return math.hypot(a[0] - b[0], a[1] - b[1])
    if not _is_vector(a):
        return b.shape_distance(a)
    return b.distance(a)


def _dot(a, b):
    total = None
    for x, y in zip(a, b, strict=True):
        if _is_zero(x) or _is_zero(y):
            continue
        total = planar.accumulate(total, x * y)
    return 0.0 if total is None else total


def _scalar_dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _norm(a):
    return np.sqrt(_dot(a, a))


def _scalar_length(a) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def _unit(a):
    return planar.normalised(a, _norm(a))  # the zero vector (to within EPS) stays zero


def _scalar_unit(a):
    """``a / |a|``; the zero vector (shorter than EPS) stays zero."""
    length = _scalar_length(a)
    if length <= EPS:
        return 0.0, 0.0, 0.0
    return a[0] / length, a[1] / length, a[2] / length


def _along(a, b):
    """The signed length of ``a`` along ``b``'s direction (0 when ``b`` is the zero vector)."""
    return _dot(a, _unit(b))


def _across(a, b):
    """The length of ``a``'s part square to ``b``: ``a`` less its projection on ``b``."""
    u = _unit(b)
    t = _along(a, b)
    return _norm(tuple(x - t * y for x, y in zip(a, u, strict=True)))


def _scalar_along(a, b) -> float:
    u = _scalar_unit(b)
    return a[0] * u[0] + a[1] * u[1] + a[2] * u[2]


def _scalar_across(a, b) -> float:
    u = _scalar_unit(b)
    t = a[0] * u[0] + a[1] * u[1] + a[2] * u[2]
    return math.sqrt(sum((a[i] - t * u[i]) ** 2 for i in range(3)))


def _direction(p, q):
    return planar.direction_xy(p[0], p[1], q[0], q[1]) + (0.0,)


def _scalar_direction(p, q):
    """Unit planar direction from p to q; zero when they are no more than EPS apart."""
    dx, dy = q[0] - p[0], q[1] - p[1]
    length = math.hypot(dx, dy)
    if length <= EPS:
        return 0.0, 0.0, 0.0
    return dx / length, dy / length, 0.0


def _nearest(shape, point):
    x, y = shape.nearest_xy(point[0], point[1])
    return x, y, shape.z


def _normal(shape, point):
    x, y = shape.normal_xy(point[0], point[1])
    return x, y, 0.0


def _exp(a: float) -> float:
    try:
        return math.exp(a)
    except OverflowError:
        return INF


def _log(a: float) -> float:
    if math.isnan(a) or a < 0:
        return NAN
    return -INF if a == 0.0 else math.log(a)


def _sqrt(a: float) -> float:
    return NAN if a < 0 else math.sqrt(a)


def _periodic(fn):
    def apply(a: float) -> float:
        return NAN if math.isinf(a) or math.isnan(a) else fn(a)
    return apply


def _fold(fn, args):
    result = args[0]
    for arg in args[1:]:
        result = fn(result, arg)
    return result


def _smallest(*values: float) -> float:
    return NAN if any(math.isnan(x) for x in values) else min(values)


def _largest(*values: float) -> float:
    return NAN if any(math.isnan(x) for x in values) else max(values)


def _clip(x: float, low: float, high: float) -> float:
    return _smallest(_largest(x, low), high)


def _point(x, y, z=0.0):
    return x, y, z


def _scalar_point(x: float, y: float, z: float = 0.0):
    return float(x), float(y), float(z)


def _one(kind: str = SCALAR) -> tuple[Signature, ...]:
    return (((kind,), kind),)


FUNCTIONS: dict[str, Function] = {f.name: f for f in (
    Function("dist", (((POINT, POINT), SCALAR), ((POINT, SHAPE), SCALAR), ((SHAPE, SHAPE), SCALAR)),
             "planar distance between two points, from a point to a shape (0 inside a closed shape), or between "
             "two shapes (0 where they touch or overlap)",
             _dist, _scalar_dist),
    Function("dist3", (((POINT, POINT), SCALAR),), "3D distance between two points",
             lambda a, b: _norm(_subtract(a, b)), lambda a, b: _scalar_length(_scalar_subtract(a, b))),
    Function("dot", (((VECTOR, VECTOR), SCALAR),), "dot product of two vectors", _dot, _scalar_dot),
    Function("dir", (((POINT, POINT), VECTOR),), "unit planar direction from the first point to the second",
             _direction, _scalar_direction),
    Function("norm", (((VECTOR,), SCALAR),), "length of a vector", _norm, _scalar_length),
    Function("unit", _one(VECTOR), "a vector scaled to unit length", _unit, _scalar_unit),
    Function("along", (((VECTOR, VECTOR), SCALAR),), "along(a, b): the signed length of a along b's direction "
             "(how far in front of v: along(u.position - v.position, v.forward))", _along, _scalar_along),
    Function("across", (((VECTOR, VECTOR), SCALAR),), "across(a, b): the length of a's part square to b (how "
             "far to v's side: across(u.position - v.position, v.forward))", _across, _scalar_across),
    Function("nearest", (((SHAPE, POINT), POINT),), "the point of a shape's boundary nearest to a point",
             _nearest, lambda shape, point: shape.nearest(point)),
    Function("normal", (((SHAPE, POINT), VECTOR),),
             "outward unit normal of a shape's boundary at the point nearest to a point",
             _normal, lambda shape, point: shape.normal(point)),
    Function("overhang", (((SHAPE, SHAPE), SCALAR),),
             "how far the first shape reaches outside the second, a closed shape: 0 when it lies wholly inside",
             lambda inner, outer: outer.overhang_xy(inner), lambda inner, outer: outer.overhang(inner)),
    Function("within", (((SHAPE, SHAPE), SCALAR),),
             "how far the first shape is from lying wholly inside the second at the second's height: its overhang "
             "plus the height between them (within(u.footprint, v.footprint): on the floor under v)",
             lambda inner, outer: outer.overhang_xy(inner) + np.abs(inner.z - outer.z),
             lambda inner, outer: outer.overhang(inner) + abs(inner.z - outer.z)),
    Function("point", (((SCALAR, SCALAR), POINT), ((SCALAR, SCALAR, SCALAR), POINT)),
             "point(x, y) or point(x, y, z): the point at those coordinates of the room (metres from its origin; "
             "z = 0, the floor, unless given)", _point, _scalar_point),
    Function("x", ((((POINT,), SCALAR),)), "x(p): a point's x coordinate in the room (x(u.position) < 0: u stands "
             "west of the origin)", lambda p: p[0], lambda p: p[0]),
    Function("y", ((((POINT,), SCALAR),)), "y(p): a point's y coordinate in the room", lambda p: p[1],
             lambda p: p[1]),
    Function("z", ((((POINT,), SCALAR),)), "z(p): a point's height above the floor", lambda p: p[2], lambda p: p[2]),
    Function("exp", _one(), "e to the power x", np.exp, _exp),
    Function("log", _one(), "natural logarithm", np.log, _log),
    Function("sqrt", _one(), "square root", np.sqrt, _sqrt),
    Function("abs", _one(), "absolute value", np.abs, abs),
    Function("cos", _one(), "cosine (radians)", np.cos, _periodic(math.cos)),
    Function("sin", _one(), "sine (radians)", np.sin, _periodic(math.sin)),
    Function("min", (((SCALAR, SCALAR, "*"), SCALAR),), "smallest of two or more scalars",
             lambda *args: _fold(np.minimum, args), _smallest),
    Function("max", (((SCALAR, SCALAR, "*"), SCALAR),), "largest of two or more scalars",
             lambda *args: _fold(np.maximum, args), _largest),
    Function("clip", (((SCALAR, SCALAR, SCALAR), SCALAR),), "clip(x, lo, hi): x limited to [lo, hi]",
             np.clip, _clip),
)}


# -- attributes --------------------------------------------------------------------------------------------

_XYZ = (X, Y, Z)
_PLACED = (X, Y, Z, YAW)  # anchors and shapes: placed by the position and turned by the yaw


def _scalar_facing(yaw: float):
    return math.cos(yaw), math.sin(yaw), 0.0


def _scalar_anchor(pose, anchor):
    return (*pose.to_world(*anchor.offset), pose.z + anchor.height)


def _anchor(name: str, help: str, needs: str) -> Attribute:
    return Attribute(name, POINT, help, lambda poses, anchor: planar.anchor_xyz(anchor, poses), _scalar_anchor,
                     _PLACED, lambda category, label: getattr(category, name), needs)


def _size(name: str, help: str) -> Attribute:
    return Attribute(name, SCALAR, help, lambda poses, value: value, lambda pose, value: value,
                     of=lambda category, label: float(getattr(category, name)))


def _posed(pose, shape):
    return shape.posed(pose)


def _top(category, label: str | None):
    return category.tops[label] if label is not None else next(iter(category.tops.values()))


_POSITION = Attribute("position", POINT, "the instance's position p (on the floor for characters and furniture)",
                      lambda poses, _: (poses.x, poses.y, poses.z), lambda pose, _: (pose.x, pose.y, pose.z), _XYZ)
_BOUNDARY = Attribute("boundary", SHAPE, "the footprint's boundary as a closed shape", _posed, _posed, _PLACED,
                      lambda category, label: category.footprint)

ATTRIBUTES: dict[str, Attribute] = {a.name: a for a in (
    _POSITION,
    replace(_POSITION, name="p", help="short for position"),
    Attribute("forward", VECTOR, "the body (or object) forward unit vector f",
              lambda poses, _: poses.cos_sin + (0.0,), lambda pose, _: _scalar_facing(pose.yaw), (YAW,)),
    Attribute("head_forward", VECTOR, "a character's head forward unit vector f^head (body yaw plus head yaw)",
              lambda poses, _: poses.head_cos_sin + (0.0,), lambda pose, _: _scalar_facing(pose.yaw + pose.head),
              (YAW, HEAD), needs="head"),
    _anchor("head", "a character's head point", "head"),
    _anchor("hand", "a character's hand point (where held items go)", "hand"),
    _anchor("seat", "the seat point of a seat (where a sitter goes)", "seat"),
    _anchor("lie", "the point of a place to lie (a bed) where a lying body's centre goes, at the mattress", "lie"),
    _BOUNDARY,
    replace(_BOUNDARY, name="footprint", help="same as boundary"),
    Attribute("side", SHAPE, "side(name): a named side of the footprint (a box has front, back, left, right)",
              _posed, _posed, _PLACED, lambda category, label: Side(category.sides[label], category.footprint),
              needs="sides", label="required", label_noun="side"),
    Attribute("top", SHAPE, "top or top(name): a top surface, a closed shape at its height", _posed, _posed,
              _PLACED, _top, needs="tops", label="optional", label_noun="top surface"),
    _size("radius", "the bounding-circle radius (static)"),
    _size("height", "the instance's height: the top of its highest band (static)"),
)}


@dataclass(frozen=True)
class RoomValue:
    """A name of the room's geometry, the same in every expression: ``room``, ``walls``.

    ``of(room)`` is the spec data its shape is made of (a :class:`~dsl.geometry.Footprint` for the floor, the
    :class:`~dsl.geometry.Walls`), from the spec's :class:`~dsl.geometry.Room`; each evaluator turns it
    into its own local shape once and places it at the room's origin (it never moves)."""

    name: str
    type: str
    help: str
    of: Callable[[Any], Any]


NAMES: dict[str, RoomValue] = {n.name: n for n in (
    RoomValue("room", SHAPE, "the room's floor: a closed shape, its outline", lambda room: room.floor()),
    RoomValue("walls", SHAPE, "the room's walls: the outline's segments that no door opens, with their normals "
              "pointing out of the room", lambda room: room.walls()),
    *(RoomValue(f"{side}_wall", SHAPE, f"the room's {side} wall ({axis}), as walls: its segments that no door opens",
                lambda room, side=side: room.wall(side))
      for side, axis in (("north", "+y"), ("south", "-y"), ("east", "+x"), ("west", "-x"))),
)}


def match_call(name: str, arg_types: tuple[str, ...]) -> str | None:
    """The result type of ``name(args)``, or ``None`` when no signature matches.

    >>> match_call("dist", ("point", "shape")), match_call("max", ("scalar",) * 4), match_call("dot", ())
    ('scalar', 'scalar', None)
    """
    for params, result in FUNCTIONS[name].signatures:
        if params and params[-1] == "*":
            fixed = params[:-1]
            if len(arg_types) >= len(fixed) and all(a == fixed[min(i, len(fixed) - 1)]
                                                    for i, a in enumerate(arg_types)):
                return result
        elif tuple(arg_types) == params:
            return result
    return None


def describe_signatures(name: str) -> str:
    """``dist(point, point) | dist(point, shape)``."""
    texts = []
    for params, _ in FUNCTIONS[name].signatures:
        shown = [p if p != "*" else "..." for p in params]
        texts.append(f"{name}({', '.join(shown)})")
    return " | ".join(texts)
