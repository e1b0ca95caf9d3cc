"""Instantiation that scales: independent groups solved one after another, the budget rule, and the sparse
structures (a row index of the terms, sparse incidence) against the dense ones they replace."""

import re
import sys
from pathlib import Path

import numpy as np
import pytest

from constraints.compiler import compile_constraints
from dsl.spec import load_spec
from snippet.io import read_snippet
from snippet.model import KeyframeDescription
from snippet.resources import reference_problems, shipped_spec
from snippet.state import pose_row
from solver.decompose import independent_groups
from solver.pipeline import (
    DECOMPOSE_FROM,
    DEFAULT_ITERATIONS,
    ITERATIONS_PER_VARIABLE,
    budget,
    find_collisions,
    instantiate,
)
from solver.problem import STAGE_2D, STAGE_3D, Problem

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from dinner_service import dinner_service, dinner_spec  # noqa: E402

RESTAURANT = load_spec(shipped_spec("restaurant"))


@pytest.fixture(scope="module")
def dinner(tmp_path_factory):
    spec = dinner_spec(2, tmp_path_factory.mktemp("spec"))
    return compile_constraints(spec, dinner_service(2, 6).keyframes)


def test_tables_that_share_nobody_are_groups_of_their_own(dinner):
    groups = independent_groups(dinner)
    assert len(groups) == 2 and sorted(i for g in groups for i in g) == list(range(len(dinner.instances)))
    for g in groups:  # each group is one table's: its number is in every member's id (table1, chair1.2, ...)
        numbers = {re.match(r"[a-z]+(\d+)", dinner.instances[i]).group(1) for i in g}
        assert len(numbers) == 1


def test_a_loose_item_joins_every_group_it_may_rest_on():
    # a menu nobody holds may lie on either table: the two tables are one group then
    nodes = [("t1", "table"), ("t2", "table"), ("w1", "waiter"), ("w2", "waiter"), ("menu", "menu")]
    edges = [("w1", "t1", "on the side of"), ("w2", "t2", "on the side of")]
    compiled = compile_constraints(RESTAURANT, [KeyframeDescription.build(nodes, edges)])
    assert len(independent_groups(compiled)) == 1
    held = [("w1", "t1", "on the side of"), ("w2", "t2", "on the side of"), ("w2", "menu", "hold")]
    compiled = compile_constraints(RESTAURANT, [KeyframeDescription.build(nodes, held)])
    assert sorted(len(g) for g in independent_groups(compiled)) == [2, 3]  # held: it goes with its holder


def test_a_subset_of_everything_costs_what_the_whole_does(dinner):
    whole = dinner.subset(range(len(dinner.instances)))
    state = np.random.default_rng(1).normal(0.0, 1.0, (3, dinner.n_frames, len(dinner.instances), 5))
    np.testing.assert_allclose(whole.cost(state), dinner.cost(state))
    group = independent_groups(dinner)[1]
    part = dinner.subset(group)
    assert part.instances == [dinner.instances[i] for i in group]
    assert len(part.constraints) == sum(1 for c in dinner.constraints if c.u in set(part.instances))
    np.testing.assert_allclose(part.cost(state[:, :, group]), dinner.subset(group).cost(state[:, :, group]))


def test_the_first_group_is_solved_as_it_would_be_alone(dinner):
    # the group with the room's centre goes first, with nothing pinned: the same problem as that group alone
    decomposed = instantiate(dinner, seed=3, iterations=300, decompose=True)
    first = independent_groups(dinner)[0]
    alone = instantiate(dinner.subset(first), seed=3, iterations=300, decompose=False)
    for k, poses in enumerate(alone.snippet.poses):
        for node_id, pose in poses.items():
            assert decomposed.snippet.poses[k][node_id] == pose
    # and the verdict is the whole snippet's
    assert decomposed.total == len(dinner.constraints)
    assert len(decomposed.stages) == 4  # two stages per group


def test_later_groups_keep_clear_of_the_groups_pinned_before_them(dinner):
    result = instantiate(dinner, seed=0, decompose=True)
    assert result.satisfied / result.total >= 0.98
    # what the solves report colliding is what a problem of the whole snippet finds at the returned poses
    problem = Problem(dinner)
    state = np.zeros((dinner.n_frames, len(dinner.instances), 5))
    for k, poses in enumerate(result.snippet.poses):
        for node_id, pose in poses.items():
            state[k, dinner.instances.index(node_id)] = pose_row(pose)
    whole = find_collisions(problem, state)
    assert {(c.a, c.b) for c in result.collisions} == {(c.a, c.b) for c in whole}
    assert whole == []
    apart = state.copy()  # and a collision between groups is found: a waiter of table 2 put on table 1's
    a, b = dinner.instances.index("waiter2"), dinner.instances.index("table1")
    apart[:, a, :2] = apart[:, b, :2]
    assert any({c.a, c.b} == {"waiter2", "table1"} for c in find_collisions(problem, apart))


def test_small_snippets_are_solved_whole_by_default(dinner):
    assert sum(len(g.instances) for g in dinner.groups) < DECOMPOSE_FROM
    a = instantiate(dinner, seed=2, iterations=200)
    b = instantiate(dinner, seed=2, iterations=200, decompose=False)
    assert a.snippet.poses == b.snippet.poses


def test_the_budget_scales_with_the_variables_the_fine_stage_moves(tmp_path):
    small = Problem(compile_constraints(load_spec(reference_problems()[0].spec),
                                        read_snippet(reference_problems()[0].keyframes).keyframes))
    assert budget(small) == DEFAULT_ITERATIONS  # a small snippet keeps the fixed budget
    assert budget(small, 123) == 123  # a budget given is the budget
    big = Problem(compile_constraints(dinner_spec(2, tmp_path), dinner_service(2, 20).keyframes))
    assert ITERATIONS_PER_VARIABLE * len(big.movable(STAGE_3D)) > DEFAULT_ITERATIONS
    assert budget(big) == ITERATIONS_PER_VARIABLE * len(big.movable(STAGE_3D))


@pytest.mark.parametrize("name", [p.name for p in reference_problems()])
def test_sparse_structures_equal_the_dense_ones(name):
    p = next(p for p in reference_problems() if p.name == name)
    problem = Problem(compile_constraints(load_spec(p.spec), read_snippet(p.keyframes).keyframes))
    for stage in (STAGE_2D, STAGE_3D):
        offsets, pair_place, _, _ = problem.term_layout(stage)
        dense = np.zeros(problem.incidence(stage).shape)
        for vi in problem.movable(stage):  # the others' columns are empty
            changed = problem.changed(vi, "all")
            for gi, (group, (u_reads, v_reads)) in enumerate(zip(problem.groups, problem._group_reads, strict=True)):
                if gi in offsets:
                    keep = problem._touched(changed, group.frames, group.u_index, group.v_index, u_reads, v_reads,
                                            group.v_frames)
                    dense[offsets[gi] + np.flatnonzero(keep), vi] = 1.0
            reads = problem._floor_reads if stage == STAGE_2D else problem._band_reads
            dense[pair_place[np.flatnonzero(problem._touched(changed, *reads))], vi] = 1.0
        np.testing.assert_array_equal(problem.incidence(stage).toarray(), dense)
    for vi in range(len(problem.variables)):  # a move's pairs taken by index are the pairs selected by mask
        for kind in ("position", "yaw", "head", "all"):
            changed = problem.changed(vi, kind)
            mask = problem._touched(changed, *problem._band_reads)
            taken, chosen = problem.band_pairs.take(np.flatnonzero(mask)), problem.band_pairs.select(mask)
            assert [list(p.order) for p in taken.parts] == [list(p.order) for p in chosen.parts]
            # each group's terms the move reaches, found for all groups in one search, as tested one by one
            tested = [(gi, np.flatnonzero(problem._touched(changed, g.frames, g.u_index, g.v_index, u, v, g.v_frames)))
                      for gi, (g, (u, v)) in enumerate(zip(problem.groups, problem._group_reads, strict=True))]
            assert [(gi, list(at)) for gi, at in problem.touched_terms(vi, kind)[0]] == \
                [(gi, list(at)) for gi, at in tested if len(at)]


def test_a_fine_stage_around_a_coarse_result_drops_only_pairs_that_cannot_meet(dinner):
    # the second table's group, the first's pinned where a solve put it; the fine stage's problem keeps each position
    # within 0.5 m of a coarse result and leaves out the pinned pairs that cannot reach it there
    first, second = independent_groups(dinner)
    placed = instantiate(dinner.subset(first), seed=0, iterations=200, decompose=False)
    pins = {(k, node_id): tuple(pose_row(pose)) for k, poses in enumerate(placed.snippet.poses)
            for node_id, pose in poses.items()}
    part = dinner.subset(sorted(first + second), second)
    whole = Problem(part, pinned=pins, fixed_pairs=False)
    x0 = whole.random_params(np.random.default_rng(4), 1, STAGE_3D)[0]
    local = whole.confine(x0, 0.5)
    assert len(local.band_pairs) < len(whole.band_pairs)
    assert [(d.role, d.variable) for d in local.dims] == [(d.role, d.variable) for d in whole.dims]
    xy = [d for d, dim in enumerate(local.dims) if dim.role in ("x", "y")]
    assert (local.lower[xy] >= x0[xy] - 0.5 - 1e-12).all() and (local.upper[xy] <= x0[xy] + 0.5 + 1e-12).all()
    rng = np.random.default_rng(5)
    X = local.clip(x0 + rng.normal(0.0, 0.4, size=(64, local.dim)))  # anywhere the bounds allow
    X[:, xy] = rng.uniform(local.lower[xy], local.upper[xy], size=(64, len(xy)))
    np.testing.assert_allclose(local.cost(X), whole.cost(X), rtol=0, atol=1e-12)
    # the annealer's incremental costs on it (each move's few terms, Problem.local) agree with its whole cost
    from solver.backends import get_backend

    result = get_backend("anneal", chains=4).minimize(local, STAGE_3D, iterations=30, rng=0, x0=x0)
    assert result.fun == pytest.approx(float(whole.cost(result.x[None])[0]), abs=1e-9)
    far = whole.clip(x0 + 3.0)  # beyond the bounds the dropped pairs may meet: not the same problem there
    assert local.clip(far[None])[0][xy].tolist() != far[xy].tolist()


@pytest.mark.parametrize("name", ["serve-food", "cook-onion-soup"])
def test_a_groups_subset_is_the_group_made_again_from_those_instances(name):
    """``ConstraintGroup.subset`` (a move's groups, sliced from the whole group's arrays) gives the arrays and the
    costs of the group made again from the same instances (``finalise``), for subsets of one instance to all."""
    from dataclasses import replace

    p = next(p for p in reference_problems() if p.name == name)
    problem = Problem(compile_constraints(load_spec(p.spec), read_snippet(p.keyframes).keyframes))
    rng = np.random.default_rng(3)
    state = problem.decode(problem.random_params(rng, 4, STAGE_3D))
    checked = 0
    for group in problem.groups:
        n = len(group.instances)
        for size in sorted({1, max(n // 2, 1), n}):
            at = np.sort(rng.choice(n, size=size, replace=False))
            got = group.subset(at)
            made = replace(group, instances=[group.instances[m] for m in at])
            made.finalise(problem.index)
            for field in ("frames", "v_frames", "u_index", "v_index"):
                assert np.array_equal(getattr(got, field), getattr(made, field)), field
            for side in ("_u_side", "_v_side"):
                a, b = getattr(got, side), getattr(made, side)
                assert np.array_equal(a.rows, b.rows) and np.array_equal(a.unique_rows, b.unique_rows)
                assert np.array_equal(a.inverse, b.inverse) and a.shared == b.shared
            assert got.instances == made.instances
            assert np.array_equal(got.costs(state, 1.0), made.costs(state, 1.0))
            checked += size < n
    assert checked  # some subsets were proper ones
