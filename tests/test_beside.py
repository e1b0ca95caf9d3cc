"""Work beside the annealing (solver.beside): the budget rule's tries worked out in forked processes while the
annealing goes on give the very result of working each out at once where it is due."""

import os
import threading
import time

import numpy as np
import pytest

import solver.backends as backends
import solver.beside
from solver.backends import get_backend
from solver.beside import Beside
from solver.pipeline import instantiate
from solver.problem import STAGE_2D, STAGE_3D, Problem
from tests.test_budget_rule import compiled_for

# many tries a stage (due every 10 iterations, never capped), so that tries fall due while one is still under way
MANY = {"finish_every": 10, "finish_tries": 10 ** 9, "finish_left": 10 ** 9}


@pytest.fixture
def beside(monkeypatch):
    """Tries go to a second process whatever the machine's cores and the stage's size."""
    monkeypatch.setattr(backends, "second_core", lambda: True)
    monkeypatch.setattr(solver.beside, "BESIDE_FROM", 0)


@pytest.fixture
def here(monkeypatch):
    monkeypatch.setattr(backends, "second_core", lambda: False)


def _same_stages(a, b):
    assert len(a.stages) == len(b.stages)
    for s, t in zip(a.stages, b.stages, strict=True):
        assert (s.stop_reason, s.nit, s.nfev, s.extra["tries"]) == (t.stop_reason, t.nit, t.nfev, t.extra["tries"])
        np.testing.assert_array_equal(s.x, t.x)
        np.testing.assert_array_equal(s.population, t.population)
        np.testing.assert_array_equal(s.history, t.history)
    assert a.fun == b.fun and a.satisfied == b.satisfied


@pytest.mark.parametrize(("seed", "options", "stop"), [
    (0, MANY, "met"),  # six failed tries, then one that meets everything
    (2, MANY, "budget"),  # every try fails and the budget is spent
    (0, MANY | {"finish_every": 50}, "converged"),  # the annealing meets everything itself after failed tries
    (0, MANY | {"finish_every": 10, "finish_tries": 2}, None),  # capped: the tries due after the cap are dropped
])
def test_tries_beside_find_what_tries_here_find(request, monkeypatch, seed, options, stop):
    compiled = compiled_for("serve-food")
    request.getfixturevalue("here")
    alone = instantiate(compiled, seed=seed, iterations=1000, options=options)
    request.getfixturevalue("beside")
    besides = instantiate(compiled, seed=seed, iterations=1000, options=options)
    if stop is not None:
        assert alone.stages[-1].stop_reason == stop
    assert alone.stages[-1].extra["tries"] >= 2  # the case has several tries to settle in order
    _same_stages(alone, besides)


def test_a_stage_that_met_beside_leaves_its_generator_where_it_was_when_that_try_was_due(monkeypatch):
    """What comes after the stage draws on the generator as it would after a stage that stopped there."""
    problem = Problem(compiled_for("serve-food"))
    anneal = get_backend("anneal", **MANY)
    start = anneal.minimize(problem, STAGE_2D, iterations=300, rng=np.random.default_rng(0), lambda_start=2.0).x
    states = []
    for second in (False, True):
        monkeypatch.setattr(backends, "second_core", lambda second=second: second)
        monkeypatch.setattr(solver.beside, "BESIDE_FROM", 0)
        rng = np.random.default_rng(0)
        result = anneal.minimize(problem, STAGE_3D, iterations=800, rng=rng, x0=start)
        states.append((result.stop_reason, result.nit, result.x, rng.random(3)))
    assert states[0][0] == "met" and states[0][1] < 800
    assert states[0][:2] == states[1][:2]
    np.testing.assert_array_equal(states[0][2], states[1][2])
    np.testing.assert_array_equal(states[0][3], states[1][3])


def test_work_whose_process_dies_is_done_here():
    parent = os.getpid()

    def work():
        if os.getpid() != parent:
            os._exit(3)  # the second process dies without a word
        return "found here"

    job = Beside(work, True)
    assert job.process is not None
    assert job.result() == "found here"


def test_work_that_fails_beside_fails_here_with_its_own_error():
    def work():
        raise ValueError("no such thing")

    job = Beside(work, True)
    with pytest.raises(ValueError, match="no such thing"):
        job.result()


def test_work_not_beside_is_done_when_its_result_is_asked_for():
    done = []
    job = Beside(lambda: done.append(1) or len(done), False)
    assert job.process is None and job.ready() and not done  # ready: nothing to wait for but the work itself
    assert job.result() == 1


def test_a_result_found_beside_is_the_one_found():
    job = Beside(lambda: np.arange(5.0) ** 2, True)
    np.testing.assert_array_equal(job.result(), [0.0, 1.0, 4.0, 9.0, 16.0])
    assert job.process is None  # the process is gone once its result is in


def test_work_whose_process_hangs_is_done_here_after_the_patience(monkeypatch):
    parent = os.getpid()

    def work():
        if os.getpid() != parent:
            time.sleep(60)  # the second process hangs
        return "found here"

    monkeypatch.setattr(solver.beside, "PATIENCE", 0.5)
    started = time.perf_counter()
    job = Beside(work, True)
    assert job.result() == "found here"
    assert time.perf_counter() - started < 30  # not the hung process's minute
    assert job.process is None  # and that process is gone


def test_work_whose_process_cannot_start_is_done_here(monkeypatch):
    import multiprocessing.process

    def refuse(self):
        raise OSError("no room for a process")

    monkeypatch.setattr(multiprocessing.process.BaseProcess, "start", refuse)
    job = Beside(lambda: "found here", True)
    assert job.process is None and job.ready()  # nothing to wait for: the tries settle at once, in order
    assert job.result() == "found here"


def test_no_second_process_beside_another_thread(monkeypatch):
    """A fork copies only the forking thread: beside a server's threads (snippet play) nothing is handed over."""
    with monkeypatch.context() as alone:
        alone.setattr(solver.beside.threading, "active_count", lambda: 1)
        assert solver.beside.second_core() == (len(os.sched_getaffinity(0)) > 1)
    stop = threading.Event()
    other = threading.Thread(target=stop.wait, daemon=True)
    other.start()
    try:
        assert not solver.beside.second_core()
    finally:
        stop.set()
        other.join()
