"""Eq. 6 and Eq. 7 have one implementation each, ``position_cost`` and ``orientation_cost`` in
constraints/compiler.py: the compiled groups, and through them the solver's full and incremental costs,
run exactly these functions."""

import math
import warnings

import numpy as np
import pytest

from constraints import compiler
from constraints.compiler import compile_constraints, orientation_cost, position_cost
from dsl.spec import load_spec
from snippet.io import read_snippet
from solver.problem import STAGE_2D, STAGE_3D, Problem


@pytest.fixture(scope="module")
def take_orders():
    keyframes = read_snippet("examples/take-orders.json").keyframes
    compiled = compile_constraints(load_spec("specs/restaurant.yaml"), keyframes)
    problem = Problem(compiled)
    states = problem.decode(problem.random_params(np.random.default_rng(4), 8, STAGE_3D))
    return compiled, problem, states


def test_eq6_is_the_max_form_of_the_paper():
    d = np.linspace(-1.0, 4.0, 501)
    for D, lam in ((0.4, 1.0), (0.3, 2.0), (0.0, 1.0), (1.2, 1.5)):
        paper = np.maximum(1.0 - np.exp(lam * D - d), 0.0)
        np.testing.assert_allclose(position_cost(d, D, lam), paper, rtol=0, atol=1e-15)


def test_eq7_is_half_of_one_minus_the_clipped_suitability():
    s = np.linspace(-2.0, 2.0, 401)
    np.testing.assert_allclose(orientation_cost(s), (1.0 - np.clip(s, -1.0, 1.0)) / 2.0, rtol=0, atol=0)


def test_the_cost_functions_leave_their_input_alone_and_take_scalars():
    d = np.array([[0.1, 0.9], [2.0, 0.4]])
    s = np.array([[1.5, 0.2], [-0.3, -4.0]])
    d0, s0 = d.copy(), s.copy()
    position_cost(d, 0.4, 2.0)
    orientation_cost(s)
    np.testing.assert_array_equal(d, d0)
    np.testing.assert_array_equal(s, s0)
    assert np.ndim(position_cost(1.0, 0.4)) == 0 and np.ndim(orientation_cost(0.3)) == 0
    assert float(position_cost(1.0, 0.4)) == pytest.approx(1 - math.exp(-0.6))
    np.testing.assert_array_equal(position_cost(np.array([0, 1, 5]), 1), position_cost(np.array([0.0, 1.0, 5.0]), 1.0))
    np.testing.assert_array_equal(orientation_cost(np.array([-2, 0, 1])), [1.0, 0.5, 0.0])


def test_no_overflow_far_away():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert float(position_cost(1e300, 0.4)) == 1.0
        assert float(position_cost(-1e300, 0.4)) == 0.0


def test_the_compiled_groups_compute_exactly_the_named_functions(take_orders):
    compiled, _, states = take_orders
    kinds = {g.kind for g in compiled.groups}
    assert kinds == {"position", "orientation"}
    for group in compiled.groups:
        values = group.values(states)
        for lam in (None, 1.0, 1.5):
            if group.kind == "position":
                expected = position_cost(values, group.D, group.template.lam if lam is None else lam)
            else:
                expected = orientation_cost(values)
            np.testing.assert_array_equal(group.costs(states, lam), expected)  # bit for bit


def test_the_production_path_calls_them(monkeypatch, take_orders):
    """Replace the named functions and the compiled, full and incremental costs all change with them."""
    compiled, problem, states = take_orders
    calls = {"position": 0, "orientation": 0}

    def counting(kind, function):
        def wrapped(*args, **kwargs):
            calls[kind] += 1
            return function(*args, **kwargs)
        return wrapped

    monkeypatch.setattr(compiler, "position_cost", counting("position", position_cost))
    monkeypatch.setattr(compiler, "orientation_cost", counting("orientation", orientation_cost))
    compiled.cost(states)
    n_position = sum(g.kind == "position" for g in compiled.groups)
    assert calls == {"position": n_position, "orientation": len(compiled.groups) - n_position}

    for stage in (STAGE_2D, STAGE_3D):
        calls.update(position=0, orientation=0)
        problem.term_costs(states, 1.0, stage)
        # in 2D the orientations that turn only furniture (a chair facing its table) count too
        coarse = any(flag and g.kind == "orientation" for g, flag in zip(problem.groups, problem.coarse, strict=True))
        assert calls["position"] > 0 and (calls["orientation"] > 0) == (stage == STAGE_3D or coarse)
    vi = int(problem.movable(STAGE_3D)[0])
    calls.update(position=0, orientation=0)
    problem.local_term_costs(states, vi, 1.0, STAGE_3D, "all")
    assert sum(calls.values()) == len(problem.local(vi, "all").groups_3d) > 0

    # and what they return is what the solver's costs are made of
    monkeypatch.setattr(compiler, "position_cost", lambda d, D, lam=1.0: np.zeros(np.shape(d)))
    monkeypatch.setattr(compiler, "orientation_cost", lambda s: np.zeros(np.shape(s)))
    assert not compiled.cost(states).any()
    terms = problem.term_costs(states, 1.0, STAGE_3D, weighted=False)
    n_constraints = sum(len(g.instances) for g in problem.groups)
    assert not terms[:, :n_constraints].any()


def test_the_incremental_terms_are_the_full_terms(take_orders):
    """local_term_costs runs the same functions on the same values: the terms a move can change equal
    those of term_costs at their places, bit for bit."""
    _, problem, states = take_orders
    for stage in (STAGE_2D, STAGE_3D):
        full = problem.term_costs(states, 1.5, stage, weighted=False)
        for vi in problem.movable(stage):
            for kind in ("position", "yaw", "head", "all"):
                places = problem.local(int(vi), kind).places(stage)
                np.testing.assert_array_equal(problem.local_term_costs(states, int(vi), 1.5, stage, kind),
                                              full[:, places])
