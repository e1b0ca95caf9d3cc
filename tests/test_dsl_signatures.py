"""The declarations of the expression language (dsl/signatures.py): complete, consistent, and the one
table the type checker, the batch compiler, the scalar reference and the dependency analysis read.

Each function, operator and attribute carries a vectorised and a scalar form; here both are run on
the same random inputs, of every signature, and must agree.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from constraints import evaluate
from constraints import geometry as geo
from constraints import reference as ref
from constraints.analysis import dependencies
from constraints.compiler import compile_constraints
from dsl.errors import SpecError
from dsl.geometry import Door, Room
from dsl.parser import parse_expression
from dsl.signatures import (
    ATTRIBUTES,
    FUNCTIONS,
    NAMES,
    NEGATION,
    OPERATORS,
    POINT,
    SCALAR,
    SHAPE,
    VECTOR,
    Attribute,
    Function,
)
from dsl.spec import parse_spec
from snippet.model import KeyframeDescription
from snippet.state import HEAD, YAW, X, Y, Z

TYPES = {SCALAR, POINT, VECTOR, SHAPE}
B, M = 3, 4  # the batch: states x instances

SPEC = """
format: activity-snippets/spec
version: 1
venue: probe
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
  stool: {kind: furniture, footprint: {circle: 0.2}, bands: [{from: 0.0, to: 0.5}], seat: {height: 0.5}}
edges:
  near:
    reverse: near of
    when: u is character
    templates:
      - {name: d, kind: position, D: 0.5, d: "%s"}
"""


@cache
def _spec(d: str = "dist(u.position, v.position)"):
    return parse_spec(SPEC % d, "probe.yaml")


def _shapes():
    """(category, attribute, label) of every kind of shape the probe spec has."""
    return [("counter", "boundary", None), ("counter", "footprint", None), ("counter", "side", "bend"),
            ("counter", "top", None), ("counter", "top", "round"), ("counter", "top", "slab"),
            ("stool", "boundary", None)]


# -- random values, as a batch and as the scalars of each element ------------------------------------------


def _values(rng, kind: str):
    """A random value of ``kind``: (batch form, function giving the scalar form of element (b, m))."""
    if kind == SCALAR:
        a = rng.uniform(-3.0, 3.0, (B, M))
        return a, lambda b, m: float(a[b, m])
    if kind in (POINT, VECTOR):
        xyz = [rng.uniform(-2.0, 2.0, (B, M)) for _ in range(3)]
        if kind == VECTOR and rng.random() < 0.5:  # a planar vector: z is the constant 0.0 in the batch form
            xyz[2] = 0.0
        return tuple(xyz), lambda b, m: tuple(float(np.broadcast_to(c, (B, M))[b, m]) for c in xyz)
    if rng.random() < 0.2:  # the room's shapes (NAMES): its walls, split by a door, or its floor
        room = Room((3.0, 2.0), (Door((0.5, -1.0), 0.8),))
        outline = NAMES["walls" if rng.random() < 0.5 else "room"].of(room)
    else:
        category, name, label = _shapes()[rng.integers(len(_shapes()))]
        outline = ATTRIBUTES[name].of(_spec().categories[category], label)
    poses = np.concatenate([rng.uniform(-1, 1, (B, M, 3)), rng.uniform(-4, 4, (B, M, 2))], axis=-1)
    batch = evaluate.local_shape(outline).posed(geo.ArrayPoses(poses))
    return batch, lambda b, m: ref.local_shape(outline).posed(ref.Pose(*map(float, poses[b, m])))


def _agree(batch_value, scalar_of) -> None:
    if isinstance(batch_value, tuple):
        for k, component in enumerate(batch_value):
            _agree(component, lambda b, m, k=k: scalar_of(b, m)[k])
        return
    got = np.broadcast_to(np.asarray(batch_value, dtype=float), (B, M))
    want = np.array([[scalar_of(b, m) for m in range(M)] for b in range(B)], dtype=float)
    assert np.allclose(got, want, rtol=1e-9, atol=1e-9, equal_nan=True), (got, want)


def _arguments(params: tuple[str, ...], rng) -> tuple[str, ...]:
    if params and params[-1] == "*":  # repeat the last type: two to four arguments in all
        fixed = params[:-1]
        return fixed + (fixed[-1],) * int(rng.integers(0, 3))
    return params


# -- the declarations are complete ---------------------------------------------------------------------------


def test_every_declaration_is_complete():
    for name, function in FUNCTIONS.items():
        assert function.name == name and function.help and function.signatures
        assert callable(function.batch) and callable(function.scalar)
        for params, result in function.signatures:
            assert result in TYPES and set(params) <= TYPES | {"*"} and "*" not in params[:-1]
    for symbol, operator in [*OPERATORS.items(), ("-", NEGATION)]:
        assert operator.symbol == symbol and operator.help and callable(operator.batch) and callable(operator.scalar)
        arity = {len(params) for params, _ in operator.signatures}
        assert arity == ({1} if operator is NEGATION else {2})
        assert all(set(params) | {result} <= TYPES - {SHAPE} for params, result in operator.signatures)
    for name, attribute in ATTRIBUTES.items():
        assert attribute.name == name and attribute.help and attribute.type in TYPES
        assert callable(attribute.batch) and callable(attribute.scalar)
        assert set(attribute.reads) <= {X, Y, Z, YAW, HEAD}
        assert attribute.label in ("no", "required", "optional")
        assert (attribute.label_noun is not None) == (attribute.label != "no")
        if attribute.label != "no":  # a label names one of the category's collection named by needs
            assert attribute.needs is not None
        if attribute.type == SHAPE or attribute.static:  # category data: a shape's outline, a size
            assert attribute.of is not None
        assert attribute.static == (attribute.name in ("radius", "height"))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1))
def test_function_forms_agree(seed):
    """Every signature of every function: the vectorised form on a batch, the scalar form per element."""
    rng = np.random.default_rng(seed)
    with np.errstate(all="ignore"):
        for function in FUNCTIONS.values():
            for params, _ in function.signatures:
                args = [_values(rng, kind) for kind in _arguments(params, rng)]
                value = function.batch(*(batch for batch, _ in args))
                _agree(value, lambda b, m, args=args, function=function:
                       function.scalar(*(scalar(b, m) for _, scalar in args)))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1))
def test_operator_forms_agree(seed):
    rng = np.random.default_rng(seed)
    with np.errstate(all="ignore"):
        for operator in [*OPERATORS.values(), NEGATION]:
            for params, _ in operator.signatures:
                args = [_values(rng, kind) for kind in params]
                value = operator.batch(*(batch for batch, _ in args))
                _agree(value, lambda b, m, args=args, operator=operator:
                       operator.scalar(*(scalar(b, m) for _, scalar in args)))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1))
def test_attribute_forms_agree(seed):
    """Every attribute of every category that has it, on random poses; shapes through their queries."""
    rng = np.random.default_rng(seed)
    spec = _spec()
    poses = np.concatenate([rng.uniform(-1, 1, (B, M, 3)), rng.uniform(-4, 4, (B, M, 2))], axis=-1)
    q = tuple(rng.uniform(-1.5, 1.5, (B, M)) for _ in range(3))  # query points for the shapes
    batch_poses = geo.ArrayPoses(poses)
    for category in spec.categories.values():
        for attribute in ATTRIBUTES.values():
            if not category.has(attribute.needs):
                continue
            labels = list(getattr(category, attribute.needs)) if attribute.label == "required" else [None]
            for label in labels:
                data = None if attribute.of is None else attribute.of(category, label)
                batch_data, scalar_data = data, data
                if attribute.type == SHAPE:
                    batch_data, scalar_data = evaluate.local_shape(data), ref.local_shape(data)
                value = attribute.batch(batch_poses, batch_data)

                def scalar(b, m, attribute=attribute, scalar_data=scalar_data):
                    return attribute.scalar(ref.Pose(*map(float, poses[b, m])), scalar_data)
                if attribute.type != SHAPE:
                    _agree(value, scalar)
                    continue
                _agree(value.distance_xy(q[0], q[1]), lambda b, m, s=scalar: s(b, m).distance(
                    tuple(float(c[b, m]) for c in q)))
                _agree(value.nearest_xy(q[0], q[1]) + (value.z,), lambda b, m, s=scalar: s(b, m).nearest(
                    tuple(float(c[b, m]) for c in q)))
                _agree(value.normal_xy(q[0], q[1]), lambda b, m, s=scalar: s(b, m).normal(
                    tuple(float(c[b, m]) for c in q))[:2])


def test_attribute_dependencies_are_what_the_analysis_reports():
    """The analysis reads each attribute's declaration: its columns, and whether it is the position only."""
    spec = _spec()
    robot, counter = spec.categories["robot"], spec.categories["counter"]
    for name, attribute in ATTRIBUTES.items():
        owner = robot if robot.has(attribute.needs) else counter
        label = next(iter(getattr(owner, attribute.needs))) if attribute.label == "required" else None
        text = f"v.{name}" if label is None else f"v.{name}({label})"
        depends = dependencies(parse_expression(text), robot, owner)
        assert depends.reads_u == 0 and depends.position_only_u
        assert depends.reads_v == sum(1 << c for c in attribute.reads)
        assert depends.position_only_v == (name in ("position", "p"))


def test_closures_of_equal_category_data_share_a_key():
    """Two categories with the same seat anchor give one key; a different expression or data another."""
    spec = _spec()
    robot, counter, stool = (spec.categories[c] for c in ("robot", "counter", "stool"))
    seat = parse_expression("dist(u.position, v.seat)")
    assert dependencies(seat, robot, counter).key != dependencies(seat, robot, stool).key
    position = parse_expression("dist(u.position, v.position)")
    assert dependencies(position, robot, counter).key == dependencies(position, robot, stool).key
    assert dependencies(position, robot, stool).key != dependencies(parse_expression("dist(v.position, u.position)"),
                                                                     robot, stool).key


# -- one declaration, read by every part ---------------------------------------------------------------------


def _frames() -> list[KeyframeDescription]:
    nodes = [("r", "robot"), ("c", "counter"), ("s", "stool")]
    return [KeyframeDescription.build(nodes, [("r", "c", "near"), ("r", "s", "near")])]


def _both_costs(spec) -> tuple[np.ndarray, np.ndarray]:
    compiled = compile_constraints(spec, _frames())
    rng = np.random.default_rng(5)
    state = compiled.zero_state(3)
    state[..., :2] = rng.uniform(-2, 2, state[..., :2].shape)
    state[..., 2:] = rng.uniform(-1, 1, state[..., 2:].shape)
    vectorised = np.concatenate([group.costs(state) for group in compiled.groups], axis=1)
    return vectorised, np.array([ref.reference_costs(compiled, s) for s in state])


def test_a_function_declared_in_the_registry_alone_is_checked_compiled_and_referenced(monkeypatch):
    twice = Function("twice", (((SCALAR,), SCALAR), ((VECTOR,), VECTOR)), "the argument doubled",
                     batch=lambda a: OPERATORS["*"].batch(2.0, a), scalar=lambda a: OPERATORS["*"].scalar(2.0, a))
    monkeypatch.setitem(FUNCTIONS, "twice", twice)
    spec = parse_spec(SPEC % "twice(dist(u.position, v.position)) + norm(twice(u.forward))", "probe.yaml")
    vectorised, reference = _both_costs(spec)
    assert vectorised.shape == (3, 2) and np.allclose(vectorised, reference, rtol=0.0, atol=1e-12)
    with pytest.raises(SpecError, match=r"twice\(point\) does not fit; use twice\(scalar\) \| twice\(vector\)"):
        parse_spec(SPEC % "twice(u.position)", "probe.yaml")


def test_an_attribute_declared_in_the_registry_alone_is_checked_compiled_and_analysed(monkeypatch):
    elevation = Attribute("elevation", SCALAR, "the base height z", batch=lambda poses, _: poses.z,
                          scalar=lambda pose, _: pose.z, reads=(Z,))
    monkeypatch.setitem(ATTRIBUTES, "elevation", elevation)
    text = "dist(u.position, v.position) + u.elevation"
    spec = parse_spec(SPEC % text, "probe.yaml")
    vectorised, reference = _both_costs(spec)
    assert np.allclose(vectorised, reference, rtol=0.0, atol=1e-12)
    depends = dependencies(parse_expression(text), spec.categories["robot"], spec.categories["stool"])
    assert depends.reads_u == 0b111 and depends.position_only_u  # z and no category data: the position only
    with pytest.raises(SpecError, match="D must not depend on poses: u.elevation moves"):
        parse_spec((SPEC % "dist(u.position, v.position)").replace("D: 0.5", 'D: "u.elevation"'), "probe.yaml")
    with pytest.raises(SpecError, match="'elevation' takes no argument"):
        parse_spec(SPEC % "u.elevation(x)", "probe.yaml")


def test_the_type_checker_folds_constants_with_the_scalar_forms():
    """A divisor that is always 0 is caught with the declarations' scalar forms (radius, -, ^)."""
    with pytest.raises(SpecError, match="division by zero"):
        parse_spec(SPEC % "dist(u.position, v.position) / (v.radius - v.radius * 2 ^ 0)", "probe.yaml")
    parse_spec(SPEC % "dist(u.position, v.position) / -(v.radius ^ 2)", "probe.yaml")
    assert math.isinf(OPERATORS["^"].scalar(10.0, 400.0))


def test_along_and_across_split_an_offset_by_a_direction():
    """along: how far in front; across: how far to the side, either way (the reception's 'across the desk')."""
    along, across = FUNCTIONS["along"], FUNCTIONS["across"]
    assert along.scalar((1.0, 2.0, 0.0), (2.0, 0.0, 0.0)) == pytest.approx(1.0)
    assert along.scalar((-1.0, 2.0, 0.0), (2.0, 0.0, 0.0)) == pytest.approx(-1.0)
    assert across.scalar((1.0, -2.0, 0.0), (2.0, 0.0, 0.0)) == pytest.approx(2.0)
    assert along.scalar((1.0, 2.0, 0.0), (0.0, 0.0, 0.0)) == 0.0  # no direction: nothing along it
    offsets = (np.array([1.0, 3.0]), np.array([-2.0, 4.0]), 0.0)
    batch = across.batch(offsets, (np.array([0.0, 0.6]), np.array([1.0, 0.8]), 0.0))
    assert np.allclose(batch, [1.0, 0.0])
