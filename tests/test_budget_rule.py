"""What makes instantiation fast without changing what it finds: the budget rule (a fine stage that stops once its
polished best state meets every term), the polish's kept batch of trial states and the solver's own sparse
incidence."""

import numpy as np
import pytest

from constraints.compiler import compile_constraints
from dsl.spec import load_spec
from snippet.io import read_snippet
from snippet.resources import reference_problems
from solver.pipeline import instantiate
from solver.problem import STAGE_2D, STAGE_3D, Problem


def compiled_for(name):
    problem = next(p for p in reference_problems() if p.name == name)
    return compile_constraints(load_spec(problem.spec), read_snippet(problem.keyframes).keyframes)


@pytest.fixture(scope="module")
def serve_wine():
    return compiled_for("serve-wine")


@pytest.fixture(scope="module")
def ruled(serve_wine):
    return instantiate(serve_wine, seed=0, iterations=1000)


def test_the_budget_rule_stops_a_fine_stage_whose_polished_best_meets_everything(ruled):
    result = ruled
    fine = result.stages[-1]
    assert fine.stop_reason == "met" and fine.extra["finished"]
    assert fine.nit < 1000 - 200  # stopped before its budget of 800 was spent
    assert result.satisfied == result.total and not result.collisions
    # the stage returned its polished state, which the pipeline keeps as it is
    assert fine.fun == pytest.approx(result.fun)


def test_without_the_budget_rule_the_same_stage_runs_on(serve_wine, ruled):
    unruled = instantiate(serve_wine, seed=0, iterations=1000, options={"finish_every": 0})
    assert unruled.stages[-1].stop_reason != "met" and not unruled.stages[-1].extra["finished"]
    assert unruled.stages[-1].nit > ruled.stages[-1].nit
    np.testing.assert_array_equal(ruled.stages[0].x, unruled.stages[0].x)  # the coarse stage is not ruled


def _polish_by_copies(problem, params, sweeps=2, seek=False):
    """Problem.polish as it was written before its kept batch of trials: every step repeats the whole state."""
    x = np.array(params, dtype=float, copy=True)
    state = problem.decode(x[None])
    for _ in range(sweeps):
        for vi, roles, pattern, kind in problem._polish_steps(None):
            columns = np.array([problem.variables[vi].params[r] for r in roles])
            if pattern is problem._SQUARE:
                var = problem.variables[vi]
                trial = np.repeat(x[None], 1 + len(pattern), axis=0)
                trial[1:, var.params["yaw"]] = pattern[:, 0]
                k = var.frames[0]
                here = state[0, k, var.instance]
                parent = state[0, k, int(problem.chosen_parent(vi, x[None])[0])]
                sx, sy = problem.surface_coordinates(vi, trial[1:], np.full(len(pattern), here[0]),
                                                     np.full(len(pattern), here[1]), np.repeat(parent[None], 4, axis=0))
                trial[1:, var.params["sx"]], trial[1:, var.params["sy"]] = sx, sy
                kind = "all"
            else:
                trial = np.repeat(x[None], len(pattern), axis=0)
                trial[:, columns] = problem.clip_columns(x[columns] + pattern, columns)
            trial_state = problem.decode_move(trial, np.repeat(state, len(trial), axis=0), vi, kind)
            best = int(np.argmin(problem.local_cost(trial_state, vi, 1.0, STAGE_3D, kind, seek)))
            x, state = trial[best], trial_state[best:best + 1]
    return x


@pytest.mark.parametrize("name", ["serve-food", "cook-onion-soup"])
def test_the_polish_finds_what_repeating_the_whole_state_found(name):
    problem = Problem(compiled_for(name))
    x = problem.random_params(np.random.default_rng(4), 1, STAGE_3D)[0]
    for seek in (False, True):
        np.testing.assert_array_equal(problem.polish(x, 1, seek=seek), _polish_by_copies(problem, x, 1, seek))


def test_the_incidence_multiplies_as_its_dense_matrix(serve_wine):
    problem = Problem(serve_wine)
    rng = np.random.default_rng(2)
    for stage in (STAGE_2D, STAGE_3D):
        incidence = problem.incidence(stage)
        dense = incidence.toarray()
        assert set(np.unique(dense)) <= {0.0, 1.0} and dense.sum() == len(incidence.rows)  # each one once
        terms, variables = rng.random(dense.shape[0]), rng.random(dense.shape[1])
        np.testing.assert_allclose(incidence.T @ terms, dense.T @ terms)
        np.testing.assert_allclose(incidence @ variables, dense @ variables)
        some = np.array([3, 0, 5])
        np.testing.assert_array_equal(incidence[:, some].toarray(), dense[:, some])
        with pytest.raises(IndexError):
            incidence[1:, some]


def test_a_failed_try_changes_nothing_so_the_cap_on_tries_changes_no_result():
    """The reference serve food problem's fine stage tries twice and fails (the polished best still leaves terms
    unmet) before it converges on its own: capped after one failed try (``finish_tries``) or after any try that
    leaves a term unmet (``finish_left``), the stages find the very same states, for fewer evaluations."""
    compiled = compiled_for("serve-food")
    uncapped = instantiate(compiled, seed=0, iterations=1000, options={"finish_tries": 10 ** 9, "finish_left": 10 ** 9})
    assert uncapped.stages[-1].stop_reason == "converged"
    for cap in ({"finish_tries": 1}, {"finish_left": 0}):
        capped = instantiate(compiled, seed=0, iterations=1000, options=cap)
        assert capped.nfev < uncapped.nfev  # tries it did not make
        for a, b in zip(uncapped.stages, capped.stages, strict=True):
            np.testing.assert_array_equal(a.x, b.x)
        assert capped.fun == uncapped.fun
