"""Compile a checked expression AST into a vectorised closure over batches of poses.

``compile_expression(node, u_category, v_category)`` returns ``fn(U, V)`` where ``U`` and ``V`` are
pose arrays of shape ``(B, M, 5)``; scalars come back as ``(B, M)``, points and vectors as
``(B, M, 3)``. The AST has been type-checked by :mod:`dsl.spec`, so this pass only translates.

Inside, :func:`compile_batch` builds the closure the constraint groups call: ``fn(u, v)`` over two
:class:`~constraints.geometry.Poses`, with points and vectors as tuples of one ``(B, M)`` array per
coordinate (a coordinate that is exactly zero, such as the z of a forward vector, stays the float
``0.0`` and drops out of the arithmetic). Each function, operator and attribute is compiled to its
vectorised form as :mod:`dsl.signatures` declares it; a shape attribute's spec data becomes a
:class:`~constraints.geometry.LocalShape` once (:func:`local_shape`). The one rewrite of this pass:
``dist(p, nearest(S, p))`` is compiled as the distance from p to the boundary of S, without computing
the nearest point.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np

from constraints import geometry as geo
from dsl import ast
from dsl.geometry import Footprint, Room, Side, Surface, Walls
from dsl.signatures import ATTRIBUTES, CONSTANTS, FUNCTIONS, NAMES, NEGATION, OPERATORS, SHAPE
from dsl.spec import Category

Closure = Callable[[np.ndarray, np.ndarray], object]
BatchClosure = Callable[[geo.Poses, geo.Poses], object]


@cache
def local_shape(outline: Footprint | Surface | Side | Walls) -> geo.LocalShape:
    """The local shape made of a shape attribute's spec data (see :class:`dsl.signatures.Attribute`),
    built once per distinct value: a footprint's boundary on the floor, a top surface at its height, a
    named side with its normals turned away from the footprint's centroid, the room's walls."""
    if isinstance(outline, Walls):
        return geo.LocalShape.from_segments(outline.segments, outline.normals)
    if isinstance(outline, Side):
        return geo.LocalShape.from_polyline(outline.points, outline.footprint.centroid())
    if isinstance(outline, Surface):
        return geo.LocalShape.from_footprint(outline.footprint, outline.height)
    return geo.LocalShape.from_footprint(outline)


def compile_expression(node: ast.Node, u: Category | None, v: Category | None, room: Room | None = None) -> Closure:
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
    batch = compile_batch(node, u, v, room)

    def fn(U, V):
        value = batch(geo.ArrayPoses(U), geo.ArrayPoses(V))
        if isinstance(value, tuple):  # a point or vector: a trailing coordinate axis
            return np.stack(np.broadcast_arrays(*value), axis=-1)
        return value

    return fn


def compile_batch(node: ast.Node, u: Category | None, v: Category | None, room: Room | None = None) -> BatchClosure:
    """Translate ``node`` into ``fn(u_poses, v_poses)`` over :class:`~constraints.geometry.Poses`.

    Scalars come back as ``(B, M)`` arrays (or floats, when constant), points and vectors as tuples
    of three, shapes as :class:`~constraints.geometry.PosedShape`. ``room`` is the spec's
    :class:`~dsl.geometry.Room`, which ``room`` and ``walls`` name.
    """
    categories = {"u": u, "v": v}

    def build(n: ast.Node) -> BatchClosure:
        if isinstance(n, ast.Number):
            value = float(n.value)
            return lambda U, V: value
        if isinstance(n, ast.Name) and n.name in NAMES:
            if room is None:
                raise ValueError(f"{n.name!r} names the room's geometry: compile with the spec's room")
            shape = local_shape(NAMES[n.name].of(room)).posed(geo.STILL)
            return lambda U, V: shape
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
            fn = FUNCTIONS[n.function].batch
            args = [build(a) for a in n.args]
            if len(args) == 1:
                (a0,) = args
                return lambda U, V: fn(a0(U, V))
            if len(args) == 2:
                a0, a1 = args
                return lambda U, V: fn(a0(U, V), a1(U, V))
            return lambda U, V: fn(*(a(U, V) for a in args))
        if isinstance(n, ast.Neg):
            negate, operand = NEGATION.batch, build(n.operand)
            return lambda U, V: negate(operand(U, V))
        if isinstance(n, ast.BinOp):
            op = OPERATORS[n.op].batch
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
    attribute = ATTRIBUTES[node.name]
    form = attribute.batch
    data = None if attribute.of is None else attribute.of(category, node.label)
    if attribute.type == SHAPE:
        data = local_shape(data)
    if is_u:
        return lambda U, V: form(U, data)
    return lambda U, V: form(V, data)


def static_value(node: ast.Node, u: Category | None, v: Category | None) -> float:
    """Evaluate a static expression (a template's ``D``): numbers, radius, height."""
    value = compile_expression(node, u, v)(np.zeros((1, 1, 5)), np.zeros((1, 1, 5)))
    return float(np.asarray(value).reshape(-1)[0])
