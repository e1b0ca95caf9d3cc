"""Walks that no way keeps clear (solver.reach): a waiter shut in a pocket of tables and the wall, and one in
the open."""

import numpy as np
import pytest

from constraints.compiler import compile_constraints
from dsl.spec import load_spec
from snippet.model import KeyframeDescription
from snippet.resources import shipped_spec
from snippet.state import YAW, X, Y
from solver.reach import unreachable

RESTAURANT = load_spec(shipped_spec("restaurant"))  # an 8 m by 6 m room: x in [-4, 4]
TABLES = {"north": (3.6, 0.9), "south": (3.6, -0.9), "west": (2.8, 0.0)}  # 0.8 m by 1.2 m tops, square to the room


def walk(tables, start=(-2.0, 0.0), end=(3.6, 0.0)):
    """The compiled snippet and a state: a waiter walking from ``start`` to ``end`` among ``tables``."""
    nodes = [(name, "table") for name in tables] + [("waiter", "waiter")]
    frames = [KeyframeDescription.build(nodes, [("waiter", "waiter", "standing")]) for _ in range(2)]
    compiled = compile_constraints(RESTAURANT, frames)
    state = np.zeros((2, len(compiled.instances), 5))
    for name in tables:
        state[:, compiled.instances.index(name), [X, Y]] = TABLES[name]
    w = compiled.instances.index("waiter")
    state[0, w, [X, Y]], state[1, w, [X, Y]] = start, end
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
