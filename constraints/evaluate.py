"""Compile a checked expression AST into a vectorised closure over batches of poses.

``compile_expression(node, u_category, v_category)`` returns ``fn(U, V)`` where ``U`` and ``V`` are
pose arrays of shape ``(B, M, 5)``; scalars come back as ``(B, M)``, points and vectors as
``(B, M, 3)``. The AST has been type-checked by :mod:`dsl.spec`, so this pass only translates.

Inside, :func:`compile_batch` builds the closure the constraint groups call: ``fn(u, v)`` over two
:class:`~constraints.geometry.Poses`, with points and vectors as tuples of one ``(B, M)`` array per
coordinate (a coordinate that is exactly zero, such as the z of a forward vector, stays the float
``0.0`` and drops out of the arithmetic). ``dist(p, nearest(S, p))`` is compiled as the distance from
p to the boundary of S, without computing the nearest point.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np

from constraints import geometry as geo
from dsl import ast
from dsl.signatures import CONSTANTS
from dsl.spec import Category

Closure = Callable[[np.ndarray, np.ndarray], object]
BatchClosure = Callable[[geo.Poses, geo.Poses], object]


class LocalGeometry:
    """A category's shapes in its local frame, built once per category."""

    def __init__(self, category: Category):
        self.category = category
        self.boundary = geo.LocalShape.from_footprint(category.footprint)
        inside = category.footprint.centroid()
        self.sides = {name: geo.LocalShape.from_polyline(points, inside)
                      for name, points in category.sides.items()}
        self.tops = {name: geo.LocalShape.from_footprint(s.footprint, s.height)
                     for name, s in category.tops.items()}

    def top(self, name: str | None) -> geo.LocalShape:
        return self.tops[name] if name is not None else next(iter(self.tops.values()))


@cache
def local_geometry(category: Category) -> LocalGeometry:
    return LocalGeometry(category)


def _is_zero(x) -> bool:
    return isinstance(x, float) and x == 0.0


def _dist(a, b):
    if isinstance(b, geo.PosedShape):
        return geo.distance_xy(b, a[0], a[1])
    return geo.planar_length(a[0] - b[0], a[1] - b[1])


def _dot(a, b):
    total = None
    for x, y in zip(a, b, strict=True):
        if _is_zero(x) or _is_zero(y):
            continue
        total = geo.accumulate(total, x * y)
    return 0.0 if total is None else total


def _norm(a):
    return np.sqrt(_dot(a, a))


def _unit(a):
    return geo.normalised(a, _norm(a))  # the zero vector (to within EPS) stays zero


def _nearest(shape, point):
    x, y = geo.nearest_xy(shape, point[0], point[1])
    return x, y, shape.z


def _normal(shape, point):
    x, y = geo.normal_xy(shape, point[0], point[1])
    return x, y, 0.0


_FUNCTIONS = {
    "dist": _dist,
    "dist3": lambda a, b: _norm(_subtract(a, b)),
    "dot": _dot,
    "dir": lambda p, q: geo.direction_xy(p[0], p[1], q[0], q[1]) + (0.0,),
    "norm": _norm,
    "unit": _unit,
    "nearest": _nearest,
    "normal": _normal,
    "exp": np.exp, "log": np.log, "sqrt": np.sqrt, "abs": np.abs, "cos": np.cos, "sin": np.sin,
    "min": lambda *args: _fold(np.minimum, args),
    "max": lambda *args: _fold(np.maximum, args),
    "clip": np.clip,
}


def _fold(fn, args):
    result = args[0]
    for arg in args[1:]:
        result = fn(result, arg)
    return result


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


_OPERATORS = {
    "+": _add, "-": _subtract, "*": _scale, "/": _divide, "^": np.power,
}


def compile_expression(node: ast.Node, u: Category | None, v: Category | None) -> Closure:
    """Translate ``node`` into ``fn(U, V)`` for instances of categories ``u`` and ``v``.

    Examples
    --------
    >>> import numpy as np
    >>> from dsl.parser import parse_expression
    >>> from dsl.spec import load_spec
    >>> spec = load_spec("specs/restaurant.yaml")
    >>> fn = compile_expression(parse_expression("dist(u.position, nearest(v.boundary, u.position))"),
    ...                         spec.categories["waiter"], spec.categories["table"])
    >>> U = np.array([[[1.0, 0.0, 0, 0, 0]]]); V = np.zeros((1, 1, 5))   # table 0.8 deep along x
    >>> fn(U, V).round(3)
    array([[0.6]])
    >>> compile_expression(parse_expression("u.forward"), spec.categories["waiter"], None)(U, V)
    array([[[1., 0., 0.]]])
    """
    batch = compile_batch(node, u, v)

    def fn(U, V):
        value = batch(geo.ArrayPoses(U), geo.ArrayPoses(V))
        if isinstance(value, tuple):  # a point or vector: a trailing coordinate axis
            return np.stack(np.broadcast_arrays(*value), axis=-1)
        return value

    return fn


def compile_batch(node: ast.Node, u: Category | None, v: Category | None) -> BatchClosure:
    """Translate ``node`` into ``fn(u_poses, v_poses)`` over :class:`~constraints.geometry.Poses`.

    Scalars come back as ``(B, M)`` arrays (or floats, when constant), points and vectors as tuples
    of three, shapes as :class:`~constraints.geometry.PosedShape`.
    """
    categories = {"u": u, "v": v}

    def build(n: ast.Node) -> BatchClosure:
        if isinstance(n, ast.Number):
            value = float(n.value)
            return lambda U, V: value
        if isinstance(n, ast.Name):
            value = float(CONSTANTS[n.name])
            return lambda U, V: value
        if isinstance(n, ast.Attr):
            return _attribute(n, categories[n.target.name], n.target.name == "u")
        if isinstance(n, ast.Call):
            if _is_boundary_distance(n):  # dist(p, nearest(S, p)): no need for the nearest point itself
                shape, point = build(n.args[1].args[0]), build(n.args[0])

                def boundary_distance(U, V):
                    p = point(U, V)
                    return geo.boundary_distance_xy(shape(U, V), p[0], p[1])
                return boundary_distance
            fn = _FUNCTIONS[n.function]
            args = [build(a) for a in n.args]
            if len(args) == 1:
                (a0,) = args
                return lambda U, V: fn(a0(U, V))
            if len(args) == 2:
                a0, a1 = args
                return lambda U, V: fn(a0(U, V), a1(U, V))
            return lambda U, V: fn(*(a(U, V) for a in args))
        if isinstance(n, ast.Neg):
            operand = build(n.operand)
            return lambda U, V: _negate(operand(U, V))
        if isinstance(n, ast.BinOp):
            op = _OPERATORS[n.op]
            left, right = build(n.left), build(n.right)
            return lambda U, V: op(left(U, V), right(U, V))
        raise TypeError(f"cannot compile {n!r}")

    return build(node)


def _is_boundary_distance(n: ast.Call) -> bool:
    if n.function != "dist" or len(n.args) != 2:
        return False
    inner = n.args[1]
    return (isinstance(inner, ast.Call) and inner.function == "nearest" and len(inner.args) == 2
            and ast.unparse(inner.args[1]) == ast.unparse(n.args[0]))


def _attribute(node: ast.Attr, category: Category, is_u: bool) -> BatchClosure:
    name = node.name

    def pick(U, V) -> geo.Poses:
        return U if is_u else V

    if name in ("position", "p"):
        def position(U, V):
            poses = pick(U, V)
            return poses.x, poses.y, poses.z
        return position
    if name == "forward":
        return lambda U, V: pick(U, V).cos_sin + (0.0,)
    if name == "head_forward":
        return lambda U, V: pick(U, V).head_cos_sin + (0.0,)
    if name in ("head", "hand", "seat"):
        anchor = getattr(category, name)
        return lambda U, V: geo.anchor_xyz(anchor, pick(U, V))
    if name in ("radius", "height"):
        value = float(getattr(category, name))
        return lambda U, V: value
    local = local_geometry(category)
    if name in ("boundary", "footprint"):
        shape = local.boundary
    elif name == "side":
        shape = local.sides[node.label]
    else:  # top
        shape = local.top(node.label)
    return lambda U, V: geo.PosedShape(shape, pick(U, V))


def static_value(node: ast.Node, u: Category | None, v: Category | None) -> float:
    """Evaluate a static expression (a template's ``D``): numbers, radius, height."""
    value = compile_expression(node, u, v)(np.zeros((1, 1, 5)), np.zeros((1, 1, 5)))
    return float(np.asarray(value).reshape(-1)[0])
