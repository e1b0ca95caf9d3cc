"""Passages (docs/spec-language.md, "Passages"): two fixtures either touch or leave a walker's width between them."""

import math

import numpy as np
import pytest
from shapely import affinity
from shapely.geometry import box

from constraints.compiler import compile_constraints
from dsl.spec import load_spec
from snippet.model import KeyframeDescription
from snippet.resources import shipped_spec
from snippet.state import YAW, X, Y
from solver.pipeline import instantiate
from solver.problem import STAGE_2D, STAGE_3D, Problem

KITCHEN = shipped_spec("kitchen")


def kitchen(tmp_path, passage=None):
    """The shipped kitchen, or the kitchen with its own ``walking: passage``."""
    if passage is None:
        return load_spec(KITCHEN)
    path = tmp_path / "kitchen.yaml"
    path.write_text(f"format: activity-snippets/spec\nversion: 1\nvenue: kitchen\nextends: {KITCHEN}\n"
                    f"walking: {{passage: {passage}}}\n")
    return load_spec(path)


def two_counters(spec, between=False):
    """One keyframe: two counters and a chef at the first one or, ``between``, reaching into both: from there a
    solver without passages leaves the chef between them, the counters 1-45 cm apart."""
    edges = ([("chef", "a", "in contact with"), ("chef", "b", "in contact with")] if between
             else [("chef", "a", "on the side of")])
    frame = KeyframeDescription.build([("a", "counter"), ("b", "counter"), ("chef", "chef")],
                                      [("chef", "chef", "standing"), *edges])
    return compile_constraints(spec, (frame,))


def footprints(problem, state):
    out = []
    for name in ("a", "b"):
        x, y, yaw = (float(state[0, problem.index[name], c]) for c in (X, Y, YAW))
        out.append(affinity.translate(affinity.rotate(box(-0.3, -0.3, 0.3, 0.3), yaw, use_radians=True), x, y))
    return out


def gap(problem, state):
    a, b = footprints(problem, state)
    return a.distance(b)


def set_counter(problem, params, name, x, y, yaw):
    var = problem.variables[problem.var_of[0, problem.index[name]]]
    for role, value in (("x", x), ("y", y), ("yaw", yaw)):
        params[var.params[role]] = value


def test_the_kitchen_passage_is_a_torso_across_the_clearance_and_a_margin(tmp_path):
    spec = kitchen(tmp_path)
    assert spec.passage_width() == pytest.approx(2 * 0.2 + spec.walking_clearance + 0.05)
    assert kitchen(tmp_path, 0.8).passage_width() == 0.8
    assert kitchen(tmp_path, 0).passage_width() == 0.0


@pytest.mark.parametrize("stage", [STAGE_2D, STAGE_3D])
def test_a_gap_narrower_than_a_walker_costs_what_it_lacks_of_closed_or_open(tmp_path, stage):
    """Counters 0.3 m apart cost min(0.3, W - 0.3) = 0.2 m (times the collision weight) in both stages; flush, or
    W apart, nothing; with ``walking: {passage: 0}`` the gap is free."""
    problem = Problem(two_counters(kitchen(tmp_path)))
    off = Problem(two_counters(kitchen(tmp_path, 0)))
    width = problem.compiled.spec.passage_width()
    x = problem.random_params(np.random.default_rng(0), 1, STAGE_3D)[0]
    set_counter(problem, x, "a", -1.0, 0.0, 0.0)
    totals = []
    for between in (0.0, 0.3, width, 1.2):
        set_counter(problem, x, "b", -1.0 + 0.6 + between, 0.0, 0.0)
        assert gap(problem, problem.decode(x[None])[0]) == pytest.approx(between, abs=1e-9)
        totals.append(problem.cost(x[None], 1.0, stage)[0] - off.cost(x[None], 1.0, stage)[0])
    assert totals[0] == pytest.approx(0.0) and totals[2] == pytest.approx(0.0) and totals[3] == pytest.approx(0.0)
    assert totals[1] == pytest.approx(problem.collision_weight * (width - 0.3))
    # corner to corner, turned: the gap is the distance between the squares, not along one axis
    set_counter(problem, x, "b", -1.0 + 0.6 + 0.2, 0.6 + 0.2, math.pi / 6)
    apart = gap(problem, problem.decode(x[None])[0])
    expected = problem.collision_weight * min(apart, width - apart) if apart < width else 0.0
    assert problem.cost(x[None], 1.0, stage)[0] - off.cost(x[None], 1.0, stage)[0] == pytest.approx(expected)


def test_the_polish_closes_or_opens_a_narrow_gap(tmp_path):
    """From counters 0.3 m apart the solver's polish leaves them flush or a walker's width apart; without the
    passage rule nothing moves them and the gap stays 0.3 m."""
    outcomes = []
    for passage in (None, 0):
        problem = Problem(two_counters(kitchen(tmp_path, passage)))
        width = problem.compiled.spec.passage_width()
        x = problem.random_params(np.random.default_rng(1), 1, STAGE_3D)[0]
        set_counter(problem, x, "a", -1.0, 0.0, math.pi)  # its front to -x, where the chef stands facing it
        set_counter(problem, x, "b", -0.1, 0.0, 0.0)
        set_counter(problem, x, "chef", -1.7, 0.0, 0.0)
        polished = problem.polish(problem.polish(x), seek=True)
        outcomes.append((gap(problem, problem.decode(polished[None])[0]), width))
    (with_rule, width), (without, _) = outcomes
    assert with_rule <= 0.01 or with_rule >= width - 0.01, with_rule
    assert 0.05 < without < width - 0.05, without


def solved_gap(spec, seed):
    problem = Problem(two_counters(spec, between=True))
    poses = instantiate(problem.compiled, seed=seed, iterations=300).snippet.poses[0]
    state = np.zeros((1, problem.n_instances, 5))
    for name in ("a", "b"):
        pose = poses[name]
        state[0, problem.index[name], [X, Y, YAW]] = (pose.position[0], pose.position[1], pose.orientation)
    return gap(problem, state)


def test_solved_counters_a_chef_reaches_into_touch_or_leave_a_passage(tmp_path):
    """A chef reaching into two counters: solved, they touch or stand a walker's width apart; without the passage
    rule the chef ends between them in a gap narrower than that (1-45 cm at seeds 0-7)."""
    width = load_spec(KITCHEN).passage_width()
    gaps = [solved_gap(load_spec(KITCHEN), seed) for seed in range(3)]
    assert all(g <= 0.01 or g >= width - 0.01 for g in gaps), gaps
    without = [solved_gap(kitchen(tmp_path, 0), seed) for seed in range(3)]
    assert any(0.01 < g < width - 0.01 for g in without), without
