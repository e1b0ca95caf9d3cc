"""The instantiation problem, the backends (each over the same reference suite) and the pipeline."""

import math
import warnings

import numpy as np
import pytest

from constraints.compiler import compile_constraints
from dsl.spec import load_spec
from snippet.io import read_snippet
from snippet.resources import reference_problems
from snippet.state import HEAD, YAW, X, Y, Z
from solver.backends import BACKENDS, StageResult, _Moves, get_backend
from solver.errors import SolverError
from solver.pipeline import instantiate
from solver.problem import STAGE_2D, STAGE_3D, Problem

PROBLEMS = reference_problems()


def compiled_for(problem):
    return compile_constraints(load_spec(problem.spec), read_snippet(problem.keyframes).keyframes)


@pytest.fixture(scope="module")
def take_orders():
    problem = next(p for p in PROBLEMS if p.name == "take-orders")
    compiled = compiled_for(problem)
    return compiled, Problem(compiled)


def variable(problem, instance, frame):
    return problem.variables[problem.var_of[frame, problem.index[instance]]]


def test_the_suite_covers_the_papers_activities():
    labels = {p.label for p in PROBLEMS}
    assert {"take orders", "serve food", "serve wine", "front desk reception", "barber service",
            "presentation"} <= labels


def test_variables_follow_runs_and_attachments(take_orders):
    compiled, problem = take_orders
    table = variable(problem, "table", 0)
    assert table.kind == "fixed" and table.frames == [0, 1, 2, 3]  # the centre furniture
    chair = variable(problem, "chair1", 0)
    assert chair.kind == "free" and chair.frames == [0, 1, 2, 3]  # furniture: one variable throughout
    sitter = variable(problem, "customer1", 0)
    assert sitter.kind == "attached" and set(sitter.params) == {"yaw", "head"}  # no position of its own
    # customer2 keeps the same interactions in keyframes 0 and 1: one variable links them
    assert variable(problem, "customer2", 0) is variable(problem, "customer2", 1)
    assert variable(problem, "customer2", 1) is not variable(problem, "customer2", 2)
    assert variable(problem, "menu1", 0).kind == "attached"  # held
    assert variable(problem, "menu1", 2).kind == "surface"  # put on the table


def test_decoding_places_children_at_their_anchors(take_orders):
    compiled, problem = take_orders
    rng = np.random.default_rng(3)
    params = problem.random_params(rng, 4, STAGE_3D)
    state = problem.decode(params)
    spec = compiled.spec
    i = problem.index
    chair, sitter, menu = i["chair1"], i["customer1"], i["menu1"]
    np.testing.assert_allclose(state[:, 0, sitter, [X, Y]], state[:, 0, chair, [X, Y]])  # seat at the centre
    hand = spec.categories["customer"].hand
    yaw = state[:, 0, sitter, YAW]
    expected_x = state[:, 0, sitter, X] + np.cos(yaw) * hand.offset[0] - np.sin(yaw) * hand.offset[1]
    np.testing.assert_allclose(state[:, 0, menu, X], expected_x)
    np.testing.assert_allclose(state[:, 0, menu, Z], hand.height)
    # an item put on the table lies on its top: at the top's height, inside its footprint
    table = i["table"]
    np.testing.assert_allclose(state[:, 2, menu, Z], 0.75)
    assert np.all(np.abs(state[:, 2, menu, X] - state[:, 2, table, X]) <= 0.4 + 1e-9)
    assert np.all(np.abs(state[:, 2, menu, Y] - state[:, 2, table, Y]) <= 0.6 + 1e-9)
    assert np.all(np.abs(state[..., HEAD]) <= math.pi / 2 + 1e-9)


def test_linked_frames_count_their_constraints_once(take_orders):
    compiled, problem = take_orders
    assert sum(len(g.instances) for g in problem.groups) < len(compiled.constraints)
    kept = {(c.frame, c.u, c.v, c.edge, c.template) for g in problem.groups for c in g.instances}
    # the table does not move and the chair neither: customer1's side-of-table constraint is counted
    # once per run of customer1's variable, not once per keyframe
    side = [k for (k, u, v, e, t) in kept if u == "customer1" and e == "on the side of" and t.startswith("position")]
    assert len(side) == 1


def test_problem_cost_is_constraints_plus_collisions(take_orders):
    compiled, problem = take_orders
    params = problem.random_params(np.random.default_rng(0), 5, STAGE_3D)
    state = problem.decode(params)
    expected = problem.constraint_cost(state, 1.0, STAGE_3D) + problem.collision_weight * \
        problem.collision_depth(state, STAGE_3D).sum(axis=1)
    np.testing.assert_allclose(problem.cost(params, 1.0, STAGE_3D), expected)
    # the incremental evaluation agrees with the full one for every variable
    other = problem.clip(params + np.random.default_rng(1).normal(0, 0.3, params.shape))
    for vi in range(len(problem.variables)):
        moved = params.copy()
        for p in problem.variables[vi].params.values():
            moved[:, p] = other[:, p]
        full = problem.cost(moved, 1.0, STAGE_3D) - problem.cost(params, 1.0, STAGE_3D)
        local = (problem.local_cost(problem.decode(moved), vi, 1.0, STAGE_3D)
                 - problem.local_cost(state, vi, 1.0, STAGE_3D))
        np.testing.assert_allclose(local, full, atol=1e-9)


@pytest.mark.parametrize("problem_ref", PROBLEMS, ids=[p.name for p in PROBLEMS])
def test_merged_groups_cost_what_the_compiled_ones_do(problem_ref):
    # groups of different categories with the same geometry share one closure: every constraint
    # instance must still cost exactly what its own compiled group says
    compiled = compiled_for(problem_ref)
    problem = Problem(compiled)
    assert len(problem.groups) < len(compiled.groups)
    state = problem.decode(problem.random_params(np.random.default_rng(8), 10, STAGE_3D))
    expected = {c: costs for g in compiled.groups for c, costs in zip(g.instances, g.costs(state, 1.0).T, strict=True)}
    for group in problem.groups:
        for c, costs in zip(group.instances, group.costs(state, 1.0).T, strict=True):
            np.testing.assert_allclose(costs, expected[c], rtol=0, atol=1e-12)


MOVE_ROLES = {"position": ("x", "y", "sx", "sy"), "yaw": ("yaw",), "head": ("head",)}


@pytest.mark.parametrize("problem_ref", PROBLEMS, ids=[p.name for p in PROBLEMS])
def test_each_kind_of_move_evaluates_only_what_it_can_change(problem_ref):
    # a turn, a head turn or a shift sees only the terms reading what it changes, and re-decodes only
    # the rows it changes; the differences must still be exactly those of the full cost
    problem = Problem(compiled_for(problem_ref))
    rng = np.random.default_rng(2)
    params = problem.random_params(rng, 6, STAGE_3D)
    state = problem.decode(params)
    other = problem.clip(params + rng.normal(0, 0.4, params.shape))
    skipped = 0
    for vi, var in enumerate(problem.variables):
        for kind, roles in MOVE_ROLES.items():
            columns = [var.params[r] for r in roles if r in var.params]
            if not columns:
                continue
            moved = params.copy()
            moved[:, columns] = other[:, columns]
            decoded = problem.decode_move(moved, state.copy(), vi, kind)
            np.testing.assert_array_equal(decoded, problem.decode(moved))
            for stage in (STAGE_2D, STAGE_3D):
                full = problem.cost(moved, 1.0, stage) - problem.cost(params, 1.0, stage)
                local = (problem.local_cost(decoded, vi, 1.0, stage, kind)
                         - problem.local_cost(state, vi, 1.0, stage, kind))
                np.testing.assert_allclose(local, full, atol=1e-9)
                # the same terms, one by one, where the stage's term vector has them; the others stay put
                places = problem.local(vi, kind).places(stage)
                before = problem.term_costs(state, 1.0, stage, weighted=False)
                after = problem.term_costs(decoded, 1.0, stage, weighted=False)
                np.testing.assert_array_equal(problem.local_term_costs(decoded, vi, 1.0, stage, kind),
                                              after[:, places])
                others = np.setdiff1d(np.arange(before.shape[1]), places)
                np.testing.assert_array_equal(after[:, others], before[:, others])
            terms = problem.local(vi, kind)
            skipped += sum(len(g.instances) for g in problem.local(vi, "all").groups_3d) - \
                sum(len(g.instances) for g in terms.groups_3d)
    assert skipped > 0  # some terms ignore some moves (a distance between positions ignores a turn)


def test_a_group_move_carries_the_characters_at_a_furniture_and_evaluates_what_it_changes():
    # the barber chair's group: the barbers standing at it or at its customer move rigidly with it, the
    # customer sits in it; the union of the touched terms gives exactly the full cost's difference
    problem = Problem(compiled_for(next(p for p in PROBLEMS if p.name == "barber-service")))
    cats = problem.compiled.categories
    chairs = [vi for vi, var in enumerate(problem.variables) if cats[var.instance].name == "barber chair"]
    assert chairs and all(problem.group(vi) for vi in chairs)
    for vi in chairs:
        assert all(problem.variables[m].character and problem.variables[m].kind == "free" for m in problem.group(vi))
    assert not any(problem.group(vi) for vi, var in enumerate(problem.variables)
                   if cats[var.instance].kind != "furniture")
    moves = _Moves(problem, STAGE_3D, 0.35, 0.6)
    rng = np.random.default_rng(5)
    params = problem.random_params(rng, 8, STAGE_3D)
    state = problem.decode(params)

    def inside(x, var):  # chains whose move the room's bounds did not clip
        columns = [var.params["x"], var.params["y"]]
        return np.all((x[:, columns] > problem.lower[columns]) & (x[:, columns] < problem.upper[columns]), axis=1)

    for vi in chairs:
        moved = moves.propose(params, rng, 1.0, state, vi, ("group", False))
        decoded = problem.decode_move(moved, state.copy(), vi, "group")
        new_state = problem.decode(moved)
        np.testing.assert_array_equal(decoded, new_state)
        # each member: the chair's shift and its turn about the chair's position, the body turned as much
        chair = problem.variables[vi]
        k = chair.frames[0]
        turn = new_state[:, k, chair.instance, YAW] - state[:, k, chair.instance, YAW]
        assert np.abs(np.sin(turn)).max() > 0.01  # some chains turn
        cos, sin = np.cos(turn), np.sin(turn)
        for m in problem.group(vi):
            member = problem.variables[m]
            f = member.frames[0]
            before = state[:, f, member.instance, [X, Y]] - state[:, f, chair.instance, [X, Y]]
            after = new_state[:, f, member.instance, [X, Y]] - new_state[:, f, chair.instance, [X, Y]]
            rotated = np.stack([cos * before[:, 0] - sin * before[:, 1], sin * before[:, 0] + cos * before[:, 1]], 1)
            rigid = inside(moved, member) & inside(moved, chair)
            assert rigid.any()
            np.testing.assert_allclose(after[rigid], rotated[rigid], atol=1e-9)
            body = new_state[:, f, member.instance, YAW] - state[:, f, member.instance, YAW]
            np.testing.assert_allclose(np.sin(body - turn), 0, atol=1e-9)
        for stage in (STAGE_2D, STAGE_3D):
            full = problem.cost(moved, 1.0, stage) - problem.cost(params, 1.0, stage)
            local = (problem.local_cost(decoded, vi, 1.0, stage, "group")
                     - problem.local_cost(state, vi, 1.0, stage, "group"))
            np.testing.assert_allclose(local, full, atol=1e-9)
            places = problem.local(vi, "group").places(stage)
            before, after = (problem.term_costs(s, 1.0, stage, weighted=False) for s in (state, decoded))
            np.testing.assert_array_equal(problem.local_term_costs(decoded, vi, 1.0, stage, "group"),
                                          after[:, places])
            others = np.setdiff1d(np.arange(before.shape[1]), places)
            np.testing.assert_array_equal(after[:, others], before[:, others])
            assert len(places) > len(problem.local(vi, "all").places(stage))


def test_band_pairs_that_can_never_meet_are_left_out():
    problem_ref = next(p for p in PROBLEMS if p.name == "serve-food")
    compiled = compiled_for(problem_ref)
    pruned, full = Problem(compiled), Problem(compiled, prune=False)
    assert len(pruned.band_pairs) < len(full.band_pairs)
    rng = np.random.default_rng(4)
    for stage_params in (pruned.random_params(rng, 20, STAGE_3D), pruned.random_params(rng, 20, STAGE_2D)):
        state = pruned.decode(stage_params)
        np.testing.assert_allclose(pruned.collision_depth(state, STAGE_3D).sum(axis=1),
                                   full.collision_depth(state, STAGE_3D).sum(axis=1), atol=1e-12)


def test_violations_are_what_met_denies_and_incidence_says_who_can_fix_them(take_orders):
    _, problem = take_orders
    rng = np.random.default_rng(5)
    params = problem.random_params(rng, 8, STAGE_3D)
    for stage in (STAGE_2D, STAGE_3D):
        violated = problem.violations(params, stage)
        np.testing.assert_array_equal(violated.any(axis=1), ~problem.met(params, stage))
        incidence = problem.incidence(stage)
        assert incidence.shape == (violated.shape[1], len(problem.variables))
        base = problem.term_costs(problem.decode(params), 1.0, stage)
        np.testing.assert_allclose(base.sum(axis=1), problem.cost(params, 1.0, stage))
        other = problem.clip(params + rng.normal(0, 0.4, params.shape))
        for vi, var in enumerate(problem.variables):
            moved = params.copy()
            for p in var.params.values():
                moved[:, p] = other[:, p]
            change = np.abs(problem.term_costs(problem.decode(moved), 1.0, stage) - base).max(axis=0)
            unchanged = incidence[:, [vi]].toarray()[:, 0] == 0
            assert np.all(change[unchanged] == 0)  # a term a variable cannot change stays put


@pytest.mark.parametrize("stage", [STAGE_2D, STAGE_3D])
def test_moves_stay_in_bounds_and_touch_one_variable(stage):
    # (or, a group move, a furniture and the characters at it)
    from solver.backends import _Moves

    problem = Problem(compiled_for(next(p for p in PROBLEMS if p.name == "barber-service")))
    moves = _Moves(problem, stage, 0.35, 0.6)
    rng = np.random.default_rng(6)
    X = problem.random_params(rng, 8, stage)
    S = problem.decode(X)
    seen = set()
    for _ in range(300):
        vi = int(moves.movable[rng.integers(len(moves.movable))])
        move = moves.pick(rng, vi)
        seen.add(move)
        new = moves.propose(X, rng, 2.0, S, vi, move)
        assert np.all(new >= problem.lower) and np.all(new <= problem.upper)
        allowed = set(problem.variables[vi].params.values())
        if move[1]:  # carried items get new places on the turned or moved furniture
            allowed |= {c for child in moves.children[vi] for c in problem.variables[child].params.values()}
        if move[0] == "group":  # the characters at the furniture move with it: their positions (and, 3D, yaws)
            roles = ("x", "y") if stage == STAGE_2D else ("x", "y", "yaw")
            allowed -= {problem.variables[vi].params[r] for r in ("head",) if r in problem.variables[vi].params}
            allowed |= {problem.variables[m].params[r] for m in problem.group(vi) for r in roles
                        if r in problem.variables[m].params}
        changed = set(np.flatnonzero((new != X).any(axis=0)))
        assert changed <= allowed
    names = {name for name, _ in seen}
    assert {"position", "yaw", "hop", "group"} <= names and (stage == STAGE_2D or {"head", "place"} <= names)


def test_a_carried_furniture_keeps_the_items_on_it_in_place():
    # the lectern turns; the laptop and the pointer lying on its top stay where they are in the world
    from solver.backends import _Moves

    problem = Problem(compiled_for(next(p for p in PROBLEMS if p.name == "presentation")))
    moves = _Moves(problem, STAGE_3D, 0.35, 0.6)
    lectern = problem.var_of[0, problem.index["lectern"]]
    assert moves.children[lectern]
    rng = np.random.default_rng(7)
    X = problem.random_params(rng, 16, STAGE_3D)
    # every item half way from the middle to where its footprint would reach the edge of the 0.5 x 0.6 m
    # top along its depth (3 to 9 cm from the middle): any turn keeps it on the top
    for child in moves.children[lectern]:
        var = problem.variables[child]
        X[:, var.params["sx"]], X[:, var.params["sy"]] = 0.5, 0.0
        if "yaw" in var.params:
            X[:, var.params["yaw"]] = 0.0
        if "surface" in var.params:
            X[:, var.params["surface"]] = 0.5
    S = problem.decode(X)
    for carry, still in ((True, True), (False, False)):
        new = X.copy()
        turn = rng.uniform(0.5, 1.5, size=len(X))
        new[:, problem.variables[lectern].params["yaw"]] = problem.clip_columns(
            X[:, problem.variables[lectern].params["yaw"]] + turn, problem.variables[lectern].params["yaw"])
        if carry:
            moves._carry(X, new, S, lectern)
        after = problem.decode(new)
        for child in moves.children[lectern]:
            var = problem.variables[child]
            on = problem.chosen_parent(child, X) == problem.index["lectern"]
            k, i = var.frames[0], var.instance
            shift = np.hypot(after[:, k, i, 0] - S[:, k, i, 0], after[:, k, i, 1] - S[:, k, i, 1])
            assert on.any()
            assert np.all(shift[on] < 1e-9) if still else np.all(shift[on] > 0.01)


def test_legs_fit_under_a_table_top_but_a_torso_does_not(take_orders):
    compiled, problem = take_orders
    state = compiled.zero_state()
    i = problem.index
    for name in compiled.instances:  # everyone far apart
        state[0, :, i[name], X] = 10.0 * (i[name] + 1)
    state[0, :, i["table"], [X, Y]] = 0.0
    # chair1 0.22 m beyond the table's edge (x = 0.4), facing the table; its sitter's legs (0-0.6 m,
    # 0.15 m ahead) reach under the top (0.70-0.75 m) in plan, its torso (0.6-1.45 m) stays clear
    for name in ("chair1", "customer1"):
        state[0, 0, i[name], X] = 0.62
        state[0, 0, i[name], YAW] = math.pi
    legs = compiled.categories[i["customer1"]].bands[0]
    assert 0.62 - legs.footprint.offset[0] - legs.footprint.radius < 0.4  # overlapping in plan
    assert problem.collision_depth(state, STAGE_3D)[0].max() < 1e-9
    for name in ("chair1", "customer1"):  # now the torso stands inside the table top
        state[0, 0, i[name], X] = 0.3
    assert problem.collision_depth(state, STAGE_3D)[0].max() > 0.1


@pytest.mark.parametrize("backend", sorted(BACKENDS))
@pytest.mark.parametrize("problem_ref", PROBLEMS, ids=[p.name for p in PROBLEMS])
def test_every_backend_improves_every_reference_problem(backend, problem_ref):
    problem = Problem(compiled_for(problem_ref))
    budget = {"anneal": 150, "basinhopping": 2, "dual_annealing": 2}[backend]
    options = {"basinhopping": {"local_iterations": 3},
               "dual_annealing": {"maxfun": 2000, "no_local_search": True}}.get(backend, {})
    solver = get_backend(backend, **options)
    start = problem.random_params(np.random.default_rng(0), 1, STAGE_2D)
    result = solver.minimize(problem, STAGE_2D, iterations=budget, rng=7, x0=start, lambda_start=1.0)
    assert isinstance(result, StageResult)
    assert result.x.shape == (problem.dim,) and result.nit >= 1 and result.nfev >= result.nit
    assert result.stop_reason in ("budget", "converged", "callback")
    assert np.all(result.x >= problem.lower - 1e-9) and np.all(result.x <= problem.upper + 1e-9)
    assert result.fun == pytest.approx(float(problem.cost(result.x[None], 1.0, STAGE_2D)[0]))
    assert result.fun <= float(problem.cost(start, 1.0, STAGE_2D)[0]) + 1e-9
    # the same report for every backend: the best state's poses and the coarse stage's constraints, every
    # position and the orientations of furniture (a mirror facing its user), in the compiled order
    assert result.poses.shape == (problem.n_frames, problem.n_instances, 5)
    reported = [row[0] for row in result.report]
    assert [c for c in reported if c.kind == "position"] == [c for c in problem.compiled.constraints
                                                             if c.kind == "position"] and result.message
    furniture = {i for i, c in zip(problem.compiled.instances, problem.compiled.categories, strict=True)
                 if c.kind == "furniture"}
    assert all(c.kind == "orientation" and {c.u, c.v} & furniture for c in reported if c.kind != "position")
    assert reported == [c for c in problem.compiled.constraints if c in reported]
    # and the report is what the solver's 2D stage optimises: every instance of its coarse orientation groups
    coarse = {id(c) for g, flag in zip(problem.groups, problem.coarse, strict=True) if flag and g.kind == "orientation"
              for c in g.instances}
    assert coarse <= {id(c) for c in reported if c.kind == "orientation"}
    again = solver.minimize(problem, STAGE_2D, iterations=budget, rng=7, x0=start, lambda_start=1.0)
    np.testing.assert_array_equal(again.x, result.x)  # one seed, one answer


def test_unknown_backend_lists_the_valid_ones():
    with pytest.raises(SolverError, match="valid: anneal, basinhopping, dual_annealing"):
        get_backend("simulated")


def test_ignored_options_are_warned_about():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        get_backend("anneal", chains=4, temperature=3)
    assert any("ignores option(s) temperature" in str(w.message) for w in caught)


def test_callback_stops_a_run(take_orders):
    compiled, _ = take_orders
    calls = []
    result = instantiate(compiled, iterations=400, seed=1, callback=lambda p: calls.append(p) or len(calls) >= 10)
    assert result.stages[0].stop_reason == "callback" and result.stages[0].nit == 10


def test_two_stage_anneal_solves_take_orders(take_orders):
    compiled, _ = take_orders
    result = instantiate(compiled, iterations=1500, seed=0)
    assert result.collisions == []
    assert result.satisfied / result.total >= 0.9
    assert len(result.report) == len(compiled.constraints)
    # the best state is returned: its cost is the final cost reported
    assert result.fun <= min(result.stages[-1].history) + 1e-6
    again = instantiate(compiled, iterations=1500, seed=0)
    assert again.snippet == result.snippet


def test_unsatisfiable_constraints_are_a_report_not_an_error():
    spec = load_spec("specs/restaurant.yaml")
    frames = read_snippet("examples/take-orders.json").keyframes[:1]
    from snippet.model import Edge, KeyframeDescription
    frame = frames[0]
    # the waiter must stand at the table's side and within 0.3 m of both chairs' far corners at once
    extra = (Edge("waiter", "chair1", frozenset({"in contact with"})),
             Edge("waiter", "chair2", frozenset({"in contact with"})),
             Edge("waiter", "table", frozenset({"on the side of"})))
    impossible = KeyframeDescription(frame.nodes, frame.edges + extra)
    compiled = compile_constraints(spec, [impossible])
    result = instantiate(compiled, iterations=300, seed=0)
    assert result.total == len(compiled.constraints)
    assert all(r.cost >= 0 for r in result.report)


def test_polish_never_raises_the_cost(take_orders):
    _, problem = take_orders
    for seed in range(3):
        x = problem.random_params(np.random.default_rng(seed), 1, STAGE_3D)[0]
        polished = problem.polish(x, sweeps=1)
        before, after = problem.cost(np.stack([x, polished]), 1.0, STAGE_3D)
        assert after <= before + 1e-12
        assert np.all(polished >= problem.lower) and np.all(polished <= problem.upper)


def test_proposals_for_a_side_land_just_outside_that_side():
    """A receptionist bound to the desk's back side (a side rule) is proposed places behind the desk,
    within the template's 0.4 m, not at its ends or in front of it."""
    from solver.backends import _Moves

    problem = Problem(compiled_for(next(p for p in PROBLEMS if p.name == "front-desk-reception")))
    moves = _Moves(problem, STAGE_3D, 0.1, 0.6)
    vi = problem.var_of[0, problem.index["receptionist"]]
    frames, owners, others, reaches, lines = moves.partners[vi]
    desk = problem.index["desk"]
    assert (lines[others == desk] >= 0).any()  # its position constraint with the desk (not its facing)
    rng = np.random.default_rng(2)
    S = problem.decode(problem.random_params(rng, 400, STAGE_3D))
    side = (others == desk) & (lines >= 0)
    moves.partners[vi] = tuple(a[side][:1] for a in moves.partners[vi])  # that constraint only
    wx, wy, target, _ = moves._near_partner(S, rng, vi, 400)
    # in the desk's frame: its back side is x = -0.4, y in [-1, 1]
    c, s = np.cos(target[:, YAW]), np.sin(target[:, YAW])
    dx, dy = wx - target[:, X], wy - target[:, Y]
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    assert np.all(lx <= -0.4 + 1e-9) and np.all(lx >= -0.8 - 1e-9) and np.all(np.abs(ly) <= 1.0 + 1e-9)


def test_the_coarse_stage_sees_a_long_desk_as_its_box():
    """2D colliders are footprints: standing 0.3 m behind a 2 m desk is free in the coarse stage (inside
    the desk's bounding circle of 1.08 m, which it used to be charged for)."""
    problem = Problem(compiled_for(next(p for p in PROBLEMS if p.name == "front-desk-reception")))
    state = np.zeros((1, problem.n_frames, problem.n_instances, 5))
    state[..., X] = np.arange(problem.n_instances) * 2.0 - 4.0  # everybody far apart
    state[..., Y] = 3.0
    desk, receptionist = problem.index["desk"], problem.index["receptionist"]
    state[0, :, desk, :] = 0.0
    state[0, :, receptionist, X], state[0, :, receptionist, Y] = -0.7, 0.0
    pairs = problem.floor_pairs
    mask = np.zeros(len(pairs), dtype=bool)
    for part in pairs.parts:
        pair = ((part.a == desk) & (part.b == receptionist)) | ((part.a == receptionist) & (part.b == desk))
        mask[part.order[pair]] = True
    between = pairs.select(mask)
    assert len(between) and np.all(between.penetration(state) == 0.0)
    state[0, :, receptionist, X] = -0.5  # now its 0.25 m circle reaches 0.15 m into the desk
    assert np.allclose(between.penetration(state), 0.15)


def test_the_coarse_stage_turns_furniture_by_its_orientation_constraints():
    """In 2D furniture turns, so the orientations that turn nothing else are settled there with the
    positions: the mirror facing its user, the chair turned to the mirror. A character's facing waits for
    the fine stage (in 2D characters have no yaw), and the fine stage's start keeps furniture's yaw."""
    problem = Problem(compiled_for(next(p for p in PROBLEMS if p.name == "barber-service")))
    coarse = {g.template.name for g, c in zip(problem.groups, problem.coarse, strict=True)
              if c and g.kind == "orientation"}
    fine = {g.template.name for g in problem.groups if g.kind == "orientation"}
    assert {"faces back", "the seat turns to it"} <= coarse
    assert "head towards" in fine - coarse and "face the furniture" in fine - coarse
    rng = np.random.default_rng(3)
    X = problem.random_params(rng, 4, STAGE_2D)
    start = problem.orient_greedily(X)
    furniture = [d for d, dim in enumerate(problem.dims) if dim.role == "yaw"
                 and problem.compiled.categories[problem.variables[dim.variable].instance].kind == "furniture"]
    assert furniture and np.array_equal(start[:, furniture], X[:, furniture])


def test_a_chair_facing_its_table_is_coarse_where_its_sitter_facing_the_same_table_is_not(take_orders):
    """Groups that compute one closure are merged only within a stage: the chair's 'face the furniture' turns
    furniture alone (2D), the customer's reads the customer's yaw (3D)."""
    compiled, problem = take_orders
    cats = dict(zip(compiled.instances, compiled.categories, strict=True))
    seen = set()
    for group, flag in zip(problem.groups, problem.coarse, strict=True):
        if group.kind != "orientation":
            continue
        kinds = {cats[c.u].kind for c in group.instances}
        assert len(kinds) == 1 or not flag  # never a chair and a person in one coarse group
        seen.add((kinds.pop() if len(kinds) == 1 else "mixed", flag))
    assert ("furniture", True) in seen and ("character", False) in seen


@pytest.mark.parametrize("name, venue", [("front-desk-reception", "reception"), ("cook-onion-soup", "kitchen")])
def test_the_met_seeking_polish_leaves_fewer_terms_unmet(name, venue):
    """From a random start, the plain polish settles where the summed costs balance, many terms a little beyond
    their tolerances; the second, met-seeking pass (counting unmet terms, a collision as ten) leaves fewer
    unmet, collisions included, and never more collisions."""
    snippet = read_snippet(f"examples/{name}.json")
    problem = Problem(compile_constraints(load_spec(f"specs/{venue}.yaml"), snippet.keyframes))
    x = problem.random_params(np.random.default_rng(0), 1, STAGE_3D)[0]
    plain = problem.polish(x)
    seek = problem.polish(plain, seek=True)
    before, after = (problem.violations(p[None], STAGE_3D)[0] for p in (plain, seek))
    assert after.sum() < before.sum()
    pairs = len(problem.collision_depth(problem.decode(x[None]), STAGE_3D)[0])  # the collision terms come last
    assert after[len(after) - pairs:].sum() <= before[len(before) - pairs:].sum()
