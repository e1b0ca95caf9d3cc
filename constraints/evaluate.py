"""Compile a checked expression AST into a vectorised closure over batches of poses.

``compile_expression(node, u_category, v_category)`` returns ``fn(U, V)`` where ``U`` and ``V`` are
pose arrays of shape ``(B, M, 5)``; scalars come back as ``(B, M)``, points and vectors as
``(B, M, 3)``. The AST has been type-checked by :mod:`dsl.spec`, so this pass only translates.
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


_FUNCTIONS = {
    "dist": lambda a, b: geo.dist_to_shape(a, b) if isinstance(b, geo.PosedShape) else geo.planar_dist(a, b),
    "dist3": lambda a, b: np.linalg.norm(a - b, axis=-1),
    "dot": lambda a, b: np.sum(a * b, axis=-1),
    "dir": geo.direction,
    "norm": lambda a: np.linalg.norm(a, axis=-1),
    "unit": lambda a: a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), geo.EPS),
    "nearest": geo.nearest,
    "normal": geo.normal,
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


def _scale(x, y):
    """Scalar (B, M) times vector (B, M, 3), in either order."""
    if np.ndim(x) == np.ndim(y) or np.ndim(x) == 0 or np.ndim(y) == 0:
        return x * y
    if np.ndim(x) < np.ndim(y):
        return np.expand_dims(x, -1) * y
    return x * np.expand_dims(y, -1)


def _divide(x, y):
    if np.ndim(x) > np.ndim(y) and np.ndim(y) > 0:
        return x / np.expand_dims(y, -1)
    return x / y


_OPERATORS = {
    "+": np.add, "-": np.subtract, "*": _scale, "/": _divide, "^": np.power,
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
    """
    categories = {"u": u, "v": v}

    def build(n: ast.Node) -> Closure:
        if isinstance(n, ast.Number):
            value = n.value
            return lambda U, V: value
        if isinstance(n, ast.Name):
            value = CONSTANTS[n.name]
            return lambda U, V: value
        if isinstance(n, ast.Attr):
            return _attribute(n, categories[n.target.name], n.target.name == "u")
        if isinstance(n, ast.Call):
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
            return lambda U, V: -operand(U, V)
        if isinstance(n, ast.BinOp):
            op = _OPERATORS[n.op]
            left, right = build(n.left), build(n.right)
            return lambda U, V: op(left(U, V), right(U, V))
        raise TypeError(f"cannot compile {n!r}")

    return build(node)


def _attribute(node: ast.Attr, category: Category, is_u: bool) -> Closure:
    name = node.name

    def pick(U, V):
        return U if is_u else V

    if name in ("position", "p"):
        return lambda U, V: geo.position(pick(U, V))
    if name == "forward":
        return lambda U, V: geo.forward(pick(U, V))
    if name == "head_forward":
        return lambda U, V: geo.forward(pick(U, V), head=True)
    if name in ("head", "hand", "seat"):
        anchor = getattr(category, name)
        return lambda U, V: geo.anchor_point(anchor, pick(U, V))
    if name in ("radius", "height"):
        value = getattr(category, name)
        return lambda U, V: value
    local = local_geometry(category)
    if name in ("boundary", "footprint"):
        shape = local.boundary
    elif name == "side":
        shape = local.sides[node.label]
    else:  # top
        shape = local.top(node.label)
    return lambda U, V: geo.pose_shape(shape, pick(U, V))


def static_value(node: ast.Node, u: Category | None, v: Category | None) -> float:
    """Evaluate a static expression (a template's ``D``): numbers, radius, height."""
    value = compile_expression(node, u, v)(np.zeros((1, 1, 5)), np.zeros((1, 1, 5)))
    return float(np.asarray(value).reshape(-1)[0])
