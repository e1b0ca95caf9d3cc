"""Walks that no way keeps clear (solver.reach): a waiter shut in a pocket of tables and the wall, and one in
the open."""

import numpy as np
import pytest

from constraints.compiler import compile_constraints
from dsl.spec import load_spec
from snippet.model import KeyframeDescription
from snippet.resources import shipped_spec
from snippet.state import YAW, X, Y
from solver.colliders import CIRCLE
from solver.reach import unreachable

RESTAURANT = load_spec(shipped_spec("restaurant"))  # an 8 m by 6 m room: x in [-4, 4]
TABLES = {"north": (3.6, 0.9), "south": (3.6, -0.9), "west": (2.8, 0.0)}  # 0.8 m by 1.2 m tops, square to the room


def walk(tables, start=(-2.0, 0.0), end=(3.6, 0.0), path=None):
    """The compiled snippet and a state: a waiter walking from ``start`` to ``end`` among ``tables`` (or through
    the places of ``path``, one keyframe each)."""
    places = np.asarray([start, end] if path is None else path, dtype=float)
    nodes = [(name, "table") for name in tables] + [("waiter", "waiter")]
    frames = [KeyframeDescription.build(nodes, [("waiter", "waiter", "standing")]) for _ in range(len(places))]
    compiled = compile_constraints(RESTAURANT, frames)
    state = np.zeros((len(places), len(compiled.instances), 5))
    for name in tables:
        state[:, compiled.instances.index(name), [X, Y]] = TABLES[name]
    w = compiled.instances.index("waiter")
    state[:, w, X], state[:, w, Y] = places[:, 0], places[:, 1]
    state[:, w, YAW] = 0.0
    return compiled, state, w


def test_a_pocket_shut_by_tables_and_the_wall_has_no_way_in():
    compiled, state, w = walk(["north", "south", "west"])
    assert [(b.frame, b.instance) for b in unreachable(compiled, state)] == [(0, w)]


@pytest.mark.parametrize("gone", sorted(TABLES))
def test_with_any_table_of_the_pocket_gone_the_walk_has_a_way(gone):
    compiled, state, _ = walk([name for name in TABLES if name != gone])
    assert unreachable(compiled, state) == []


@pytest.mark.parametrize("moved", [0.0, 0.005])
def test_who_stands_still_or_barely_shifts_walks_nowhere(moved):
    compiled, state, w = walk(["north", "south", "west"], start=(3.6, 0.0), end=(3.6 + moved, 0.0))
    assert unreachable(compiled, state) == []


def test_a_walker_out_of_the_pocket_is_as_stuck_as_one_walking_in():
    compiled, state, w = walk(["north", "south", "west"], start=(3.6, 0.0), end=(-2.0, 1.0))
    assert [b.instance for b in unreachable(compiled, state)] == [w]


def test_a_clear_straight_way_says_what_the_grid_says(monkeypatch):
    """The shortcut (a straight way clear of every inflated obstacle by two cells) never says walkable where the
    grid's labelling says not: random walks among the pocket's tables, with the shortcut and without it."""
    from solver import reach

    rng = np.random.default_rng(7)
    compiled, state, w = walk(["north", "south", "west"])
    states = []
    for _ in range(40):
        s = state.copy()
        s[0, w, [X, Y]] = rng.uniform([-3.6, -2.6], [3.8, 2.6])
        s[1, w, [X, Y]] = rng.uniform([-3.6, -2.6], [3.8, 2.6])
        states.append(s)
    fast = [unreachable(compiled, s) for s in states]
    calls = []

    def never_clear(*args):
        calls.append(args)
        return 0.0
    monkeypatch.setattr(reach, "_segment_distance", never_clear)
    assert [unreachable(compiled, s) for s in states] == fast
    assert calls  # the shortcut was asked, and answered with the grid
    assert sum(not f for f in fast) > 5 and sum(bool(f) for f in fast) > 0  # both verdicts were tested


def test_the_distance_from_a_segment_to_a_box_and_a_circle():
    from solver.colliders import BOX
    from solver.reach import _segment_distance

    box = (BOX, 0.0, 0.0, 1.0, 0.5)  # 2 m by 1 m, at the origin unturned
    assert _segment_distance(box, (0.0, 0.0, 0.0), (-3.0, 0.0), (3.0, 0.0)) == 0.0  # straight through
    assert _segment_distance(box, (0.0, 0.0, 0.0), (-3.0, 1.5), (3.0, 1.5)) == pytest.approx(1.0)  # passing by
    assert _segment_distance(box, (0.0, 0.0, 0.0), (2.0, 2.0), (3.0, 3.0)) == pytest.approx(np.hypot(1.0, 1.5))
    assert _segment_distance(box, (0.0, 0.0, np.pi / 2), (-3.0, 1.5), (3.0, 1.5)) == pytest.approx(0.5)  # turned
    circle = (CIRCLE, 0.0, 0.0, 0.5, 0.5)
    assert _segment_distance(circle, (1.0, 1.0, 0.0), (-2.0, 0.0), (2.0, 0.0)) == pytest.approx(0.5)


def test_connected_says_what_a_labelling_says():
    from scipy import ndimage

    from solver.reach import connected

    rng = np.random.default_rng(3)
    for density in (0.3, 0.45, 0.6):
        for _ in range(20):
            free = rng.random((23, 17)) > density
            labels, _ = ndimage.label(free)
            for _ in range(10):
                a = (int(rng.integers(23)), int(rng.integers(17)))
                b = (int(rng.integers(23)), int(rng.integers(17)))
                expected = bool(free[a] and free[b] and labels[a] == labels[b])
                assert connected(free, a, b) == expected
    one = np.ones((5, 5), dtype=bool)
    one[2, :] = False  # a wall across the rows: no way from one side to the other
    assert not connected(one, (0, 0), (4, 4)) and connected(one, (0, 0), (1, 4))


def test_the_later_transitions_judged_in_a_second_process_get_the_same_verdicts(monkeypatch):
    """Each transition is judged on its own, so a second process judging the later half of them (where a second
    core is free) finds the very walks one process finds, in the same order: 12 keyframes of a waiter walking to
    random spots among the pocket's tables, some into it."""
    from solver import reach

    path = np.random.default_rng(3).uniform([-3.6, -2.6], [3.8, 2.6], size=(12, 2))
    path[[2, 7, 10]] = 3.6, 0.0  # into the pocket and out again
    compiled, state, _ = walk(["north", "south", "west"], path=path)
    monkeypatch.setattr(reach, "second_core", lambda: False)
    alone = unreachable(compiled, state)
    assert len(alone) >= 4  # the walks into the pocket and out of it
    begun = []

    class Recorded(reach.Beside):
        def __init__(self, work, parallel):
            super().__init__(work, parallel)
            begun.append(self.process is not None)
    monkeypatch.setattr(reach, "second_core", lambda: True)
    monkeypatch.setattr(reach, "Beside", Recorded)
    assert unreachable(compiled, state) == alone
    assert begun == [True]  # the later half was judged in a second process
