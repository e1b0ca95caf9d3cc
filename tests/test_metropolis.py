"""The Metropolis–Hastings step of the annealer (section 6.2): Eq. 9's acceptance and Eq. 8's Boltzmann
choice among candidate moves, as :class:`solver.metropolis.Metropolis`, and the annealer using it."""

import math

import numpy as np
import pytest
from scipy.special import softmax

from constraints.compiler import compile_constraints
from dsl.spec import load_spec
from snippet.io import read_snippet
from solver import backends
from solver.backends import get_backend
from solver.metropolis import Metropolis
from solver.problem import STAGE_2D, STAGE_3D, Problem

N = 200_000  # draws for the statistical tests: one standard error of a frequency is at most 0.0011


def bound(p, n=N):
    """Six standard errors of a frequency with probability p over n draws (a false failure about once in
    five hundred million runs), and never less than 1e-3."""
    return max(6.0 * math.sqrt(p * (1.0 - p) / n), 1e-3)


@pytest.mark.parametrize("t", [1e-9, 1e-3, 0.5, 10.0])
def test_an_improvement_or_an_equal_cost_is_always_accepted(t):
    rng = np.random.default_rng(0)
    C = rng.uniform(0.0, 5.0, size=N)
    better = C - rng.uniform(0.0, 1.0, size=N)
    assert Metropolis(t).accept(C, better, rng).all()
    assert Metropolis(t).accept(C, C.copy(), rng).all()


@pytest.mark.parametrize("delta, t", [(0.3, 0.5), (0.05, 0.05), (1.0, 2.0), (0.2, 0.1)])
def test_a_worse_state_is_accepted_with_frequency_exp_minus_delta_over_t(delta, t):
    rng = np.random.default_rng(1)
    C = np.full(N, 2.0)
    accepted = Metropolis(t).accept(C, C + delta, rng)
    p = math.exp(-delta / t)
    assert abs(accepted.mean() - p) < bound(p)
    assert Metropolis(t).probability(C[:1], C[:1] + delta)[0] == pytest.approx(p, rel=1e-12)


@pytest.mark.parametrize("t", [1e-12, 1e-100, 1e-300])
def test_a_worse_state_is_never_accepted_as_t_goes_to_zero(t):
    rng = np.random.default_rng(2)
    C = rng.uniform(0.0, 1.0, size=N)
    assert not Metropolis(t).accept(C, C + 1e-6, rng).any()


def test_the_same_seed_gives_the_same_decisions():
    C = np.linspace(0.0, 1.0, 1000)
    C_new = C[::-1].copy()
    m = Metropolis(0.3)
    a = m.accept(C, C_new, np.random.default_rng(7))
    b = m.accept(C, C_new, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, m.accept(C, C_new, np.random.default_rng(8)))
    candidates = np.random.default_rng(0).uniform(0.0, 1.0, size=(1000, 3))
    np.testing.assert_array_equal(m.choose(candidates, np.random.default_rng(7)),
                                  m.choose(candidates, np.random.default_rng(7)))


def test_the_random_stream_is_one_uniform_per_chain_and_one_gumbel_per_candidate():
    """What the solver's reproducibility rests on: the draws do not depend on the costs."""
    m = Metropolis(0.2)
    rng, reference = np.random.default_rng(5), np.random.default_rng(5)
    m.accept(np.zeros(16), np.ones(16), rng)
    reference.random(16)
    m.choose(np.ones((16, 3)), rng)
    reference.gumbel(size=16 * 3)
    assert rng.random() == reference.random()


def test_the_decisions_are_those_of_the_inline_expressions_it_replaced():
    # the annealer's loop before the object existed, kept here as the oracle: bit for bit the same
    rng = np.random.default_rng(11)
    chains, tries, t = 16, 3, 0.37
    m = Metropolis(t)
    for _ in range(50):
        C = rng.uniform(0.0, 3.0, size=chains)
        C_new = C.repeat(tries) + rng.normal(0.0, 0.5, size=chains * tries)
        seed = int(rng.integers(2**32))
        old, new = np.random.default_rng(seed), np.random.default_rng(seed)
        score = (C_new.min() - C_new) / t + old.gumbel(size=chains * tries)
        old_pick = np.arange(chains) * tries + np.argmax(score.reshape(chains, tries), axis=1)
        new_pick = np.arange(chains) * tries + m.choose(C_new.reshape(chains, tries), new)
        np.testing.assert_array_equal(old_pick, new_pick)
        old_accept = old.random(chains) < np.exp(np.minimum((C - C_new[old_pick]) / t, 0.0))
        np.testing.assert_array_equal(old_accept, m.accept(C, C_new[new_pick], new))
        m.cool(0.99)
        t *= 0.99
        assert m.t == t


@pytest.mark.parametrize("costs, t", [([0.0, 0.1, 0.3, 1.0], 0.2), ([2.0, 2.0, 2.5], 1.0), ([0.0, 0.05], 0.01)])
def test_the_eq8_choice_follows_softmax_of_minus_cost_over_t(costs, t):
    m = Metropolis(t)
    candidates = np.tile(np.array(costs), (N, 1))
    expected = softmax(-np.array(costs) / t)
    np.testing.assert_allclose(m.weights(candidates[:2]), np.tile(expected, (2, 1)), rtol=1e-12)
    picks = m.choose(candidates, np.random.default_rng(3))
    frequency = np.bincount(picks, minlength=len(costs)) / N
    for f, p in zip(frequency, expected, strict=True):
        assert abs(f - p) < bound(p)


def test_the_eq8_choice_is_per_chain_and_greedy_at_a_low_temperature():
    candidates = np.array([[0.5, 0.1, 0.9], [0.2, 0.8, 0.3], [1.0, 1.0, 0.0]])
    np.testing.assert_array_equal(Metropolis(1e-9).choose(candidates, np.random.default_rng(0)), [1, 0, 2])
    weights = Metropolis(0.4).weights(candidates)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0)
    np.testing.assert_allclose(weights, softmax(-candidates / 0.4, axis=1), rtol=1e-12)


@pytest.fixture(scope="module")
def take_orders():
    keyframes = read_snippet("examples/take-orders.json").keyframes
    compiled = compile_constraints(load_spec("specs/restaurant.yaml"), keyframes)
    return Problem(compiled)


@pytest.mark.parametrize("stage, tries", [(STAGE_2D, 3), (STAGE_3D, 3), (STAGE_3D, 1)])
def test_the_annealer_decides_with_the_metropolis_object(monkeypatch, take_orders, stage, tries):
    calls = {"accept": 0, "choose": 0, "t": []}

    class Recording(Metropolis):
        def accept(self, C, C_new, rng):
            calls["accept"] += 1
            calls["t"].append(self.t)
            return super().accept(C, C_new, rng)

        def choose(self, C_candidates, rng):
            calls["choose"] += 1
            assert C_candidates.shape == (4, tries)
            return super().choose(C_candidates, rng)

    monkeypatch.setattr(backends, "Metropolis", Recording)
    options = {"chains": 4, "tries": tries, "t_start": 0.5, "t_end": 1e-3, "polish_every": 0}
    result = get_backend("anneal", **options).minimize(take_orders, stage, iterations=60, rng=0,
                                                       lambda_start=2.0 if stage == STAGE_2D else 1.0)
    assert calls["accept"] == result.nit > 0
    assert calls["choose"] == (result.nit if tries > 1 else 0)
    # the geometric schedule from t_start, one cooling per iteration
    decay = (1e-3 / 0.5) ** (1 / 59)
    np.testing.assert_allclose(calls["t"], 0.5 * decay ** np.arange(result.nit), rtol=1e-12)
