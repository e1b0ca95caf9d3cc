"""The two-stage instantiation (section 6.2): coarse 2D, then fine 3D; or the one-stage ablation.

``instantiate(compiled, ...)`` returns an :class:`Instantiation`: the best poses found, the final
cost, each stage's result, collisions and a per-constraint report. An unsatisfiable constraint set
is not an error: the result is the best effort, and the report says what is unmet.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from constraints.compiler import CompiledConstraints, ConstraintInstance
from snippet.model import Snippet
from snippet.state import HEAD, YAW, X, Y, Z, pose_from_row, pose_row
from solver.backends import Callback, StageResult, get_backend, normalise_rng
from solver.decompose import independent_groups
from solver.errors import SolverError
from solver.problem import COLLISION_TOLERANCE, STAGE_2D, STAGE_3D, Problem
from solver.reach import unreachable

DEFAULT_ITERATIONS = 2000
ITERATIONS_PER_VARIABLE = 20  # the least budget per variable of the fine stage, where it is more (budget)
SHARE_2D = 0.2  # of the iteration budget, in the two-stage pipeline
# constraint instances: a snippet this large is solved group by group (instantiate). Where the two cost the same:
# dinner services side by side (CPU s, whole / by group): 2 tables over 10 keyframes (420 constraints) 2.3 / 2.6,
# 3 over 10 (641) 7.7 / 7.3, 2 over 20 (920) 10.0 / 3.7 and 4 over 10 (868) 21.2 / 10.1, meeting 889 and 861
# of their terms whole against all of them by group. Below it, each group's own least budget (DEFAULT_ITERATIONS)
# would cost more than it saves: the kitchen's snippets of 2-5 small groups and 70-190 constraints
DECOMPOSE_FROM = 600
NEAR = 0.5  # metres round where the coarse stage put a group, which its fine stage keeps to (_solve_groups)
RESOLVES = 2  # further solves of what puts a walker where no way leads (solver.reach), at most, per solve


@dataclass
class ConstraintReport:
    constraint: ConstraintInstance
    cost: float
    satisfied: bool


@dataclass
class Collision:
    frame: int
    a: str
    b: str
    depth: float


@dataclass
class Instantiation:
    snippet: Snippet  # with poses
    fun: float
    stages: list[StageResult]
    report: list[ConstraintReport]
    collisions: list[Collision]
    seconds: float
    backend: str
    seed: int | None
    n_stages: int
    supports: list[dict[str, str]] = field(default_factory=list)

    @property
    def satisfied(self) -> int:
        return sum(r.satisfied for r in self.report)

    @property
    def total(self) -> int:
        return len(self.report)

    @property
    def unmet(self) -> list[ConstraintReport]:
        return [r for r in self.report if not r.satisfied]

    @property
    def nit(self) -> int:
        return sum(s.nit for s in self.stages)

    @property
    def nfev(self) -> int:
        return sum(s.nfev for s in self.stages)

    @property
    def stop_reason(self) -> str:
        return self.stages[-1].stop_reason


def budget(problem: Problem, iterations: int | None = None) -> int:
    """The iteration budget of one solve: ``iterations`` where given; else :data:`DEFAULT_ITERATIONS`, or
    :data:`ITERATIONS_PER_VARIABLE` for each variable the fine stage moves where that is more: a dinner table of ten
    instances over 40 keyframes has 149 of them and gets 2,980 iterations, where the reference problems' 19-29
    get 70-105 each from the 2,000.

    >>> from types import SimpleNamespace
    >>> few, many = (SimpleNamespace(movable=lambda stage, n=n: range(n)) for n in (40, 400))
    >>> budget(few), budget(many), budget(many, 500)
    (2000, 8000, 500)
    """
    if iterations is not None:
        return iterations
    return max(DEFAULT_ITERATIONS, ITERATIONS_PER_VARIABLE * len(problem.movable(STAGE_3D)))


def _solve(problem: Problem, solver, stages: int, iterations: int, rng,
           callback, fine=None) -> tuple[list[StageResult], np.ndarray, Problem]:
    """The stages of one problem and the local polish after them: the stages' results, the best parameters and
    the problem they are of: ``fine(coarse result)``, where given, may give the fine stage and the polish another
    problem of the same parameters (:func:`_solve_groups`: one that knows only the neighbours near the group)."""
    results = []
    if stages == 2:
        n2 = max(int(iterations * SHARE_2D), 1)
        coarse = solver.minimize(problem, STAGE_2D, iterations=n2, rng=rng, lambda_start=2.0, callback=callback)
        results.append(coarse)
        if fine is not None:
            problem = fine(problem, coarse)
            coarse.population = problem.clip(coarse.population)
        # orientations were not part of the 2D stage: give the fine stage greedy ones to start from
        start = problem.orient_greedily(coarse.population)
        fine = solver.minimize(problem, STAGE_3D, iterations=iterations - n2, rng=rng, x0=start,
                               lambda_start=1.0, callback=callback)
        results.append(fine)
    else:  # the ablation of Fig. 9: straight to 3D, with the same relaxation schedule
        results.append(solver.minimize(problem, STAGE_3D, iterations=iterations, rng=rng, lambda_start=2.0,
                                       callback=callback))
    # the same local polish after every backend: small turns and shifts, one variable at a time, then toward
    # each term's tolerance (Problem.finish); a stage that stopped on a finished state (the budget rule) has had it
    best = results[-1].x if results[-1].extra.get("finished") else problem.finish(results[-1].x)
    return results, best, problem


def instantiate(compiled: CompiledConstraints, *, backend: str = "anneal", stages: int = 2, seed: int | None = 0,
                iterations: int | None = None, options: dict | None = None,
                callback: Callback | None = None, label: str = "", source: str | None = None,
                pinned=None, decompose: bool | None = None) -> Instantiation:
    """Place and pose every instance of every keyframe.

    ``pinned``: poses that stay exactly as given (real instances, section 7.4; the player's character,
    section 7.3): one mapping ``instance id -> Pose`` for every keyframe the instance is in, or a sequence
    of such mappings, one per keyframe.

    ``iterations``: the budget of each solve; None scales it with the problem (:func:`budget`).

    ``decompose``: solve the independent groups of instances (:func:`solver.decompose.independent_groups`: tables
    that share nobody) one after the other, each with a budget of its own and the groups before it pinned where
    they were put, so that it keeps clear of them; None does so for a snippet of at least
    :data:`DECOMPOSE_FROM` constraints with no pins, where one solve of everything would share one budget
    among them all. The verdict (report, collisions, cost) is always the whole snippet's.

    A solve that leaves a character standing where no way leads from its pose before or after
    (:func:`solver.reach.unreachable`: a waiter in a pocket between a table, its chairs and the wall) is done
    again, up to :data:`RESOLVES` times, with the generator where the last solve left it, and the solve with the
    fewest such walks is kept (the first on a tie): the whole problem, or the group of each such walker with every
    other group pinned where it is. Where every walk has a way, nothing is solved again and the result is that of
    the one solve. ``Instantiation.stages`` holds every solve's stages, in order.
    """
    if stages not in (1, 2):
        raise SolverError(f"stages must be 1 or 2, not {stages}")
    if iterations is not None and iterations < 2:
        raise SolverError(f"iterations must be at least 2, not {iterations}")
    started = time.perf_counter()
    solver = get_backend(backend, **(options or {}))
    rng = normalise_rng(seed)
    pins = pin_rows(compiled, pinned)
    groups = independent_groups(compiled) if not pins and decompose is not False else []
    if decompose is None:
        decompose = len(groups) > 1 and sum(len(g.instances) for g in compiled.groups) >= DECOMPOSE_FROM
    if decompose and len(groups) > 1:
        results, state, supports, fun, collisions = _solve_groups(compiled, groups, solver, stages, iterations, rng,
                                                                  callback)
    else:
        problem = Problem(compiled, pinned=pins)
        results, best, _ = _solve(problem, solver, stages, budget(problem, iterations), rng, callback)
        state = problem.decode(best[None])[0]
        blocked = unreachable(compiled, state)
        for _ in range(RESOLVES if blocked else 0):  # a walker where no way leads: solve it all again
            again, other, _ = _solve(problem, solver, stages, budget(problem, iterations), rng, callback)
            results += again
            other_state = problem.decode(other[None])[0]
            still = unreachable(compiled, other_state)
            if len(still) < len(blocked):
                best, state, blocked = other, other_state, still
            if not blocked:
                break
        fun = float(problem.cost(best[None], 1.0, STAGE_3D)[0])
        supports = problem.supports(best)
        collisions = find_collisions(problem, state)
    report = [ConstraintReport(c, cost, ok) for c, cost, ok in compiled.report(state)]  # each template's tolerance
    snippet = Snippet(label, compiled.spec.venue, compiled.keyframes, poses_from_state(compiled, state), source)
    return Instantiation(snippet, fun, results, report, collisions, time.perf_counter() - started, backend,
                         seed if isinstance(seed, int) else None, stages, supports)


def _solve_groups(compiled: CompiledConstraints, groups: list[list[int]], solver, stages: int,
                  iterations: int | None, rng, callback):
    """Each independent group solved on its own, in order (the one with the room's centre furniture first, which
    anchors the room), with every instance of the groups before it pinned where it was put and only the pairs
    that a move of its own can change (:class:`Problem` without ``fixed_pairs``). Then each group with a walker
    where no way leads (:func:`solver.reach.unreachable`) is solved again with every other group pinned, up to
    :data:`RESOLVES` times, keeping the solve with the fewest such walks. Returns every solve's stage results, the
    whole snippet's state ``(F, N, 5)``, what each surface-bound item rests on, the sum of the kept solves' final
    costs and their collisions: every pair of instances that may collide is a pair of one solve (the later group's,
    or the one solved again), so no problem of the whole snippet is built."""
    spec, cats = compiled.spec, compiled.categories
    centre = next((i for i, c in enumerate(cats) if c.kind == "furniture" and c.name == spec.center), None)
    groups = sorted(groups, key=lambda members: (centre not in members, members[0]))
    F, N = compiled.n_frames, len(compiled.instances)
    state = np.zeros((F, N, 5))
    supports: list[dict[str, str]] = [{} for _ in range(F)]
    results: list[StageResult] = []
    kept: list[tuple[float, list[Collision], list[dict[str, str]]]] = []  # per group: cost, collisions, supports

    def solve(members: list[int], placed: list[int]):
        """The constraints of ``members`` solved with ``placed`` pinned (the two may share the centre furniture):
        the stage results, the ids solved and their state, the cost, the collisions, the supports."""
        ids = sorted(set(placed) | set(members))
        pins = {(k, compiled.instances[i]): tuple(float(state[k, i, c]) for c in (X, Y, Z, YAW, HEAD))
                for i in placed for k in range(F) if compiled.present[k, i]}
        problem = Problem(compiled.subset(ids, members), pinned=pins, fixed_pairs=False)

        def near(whole: Problem, coarse: StageResult) -> Problem:
            """The fine stage's problem: each position of the group within ``NEAR`` of where the coarse stage put
            it, without the band pairs of pinned neighbours that cannot reach it there (their depth is 0 at every
            state it can take): a later group's moves no longer carry the far groups' pairs."""
            if not placed:
                return whole
            return whole.confine(coarse.x, NEAR)

        stage_results, best, used = _solve(problem, solver, stages, budget(problem, iterations), rng, callback,
                                           fine=near)
        solved = used.decode(best[None])[0]
        return (stage_results, ids, solved, float(used.cost(best[None], 1.0, STAGE_3D)[0]),
                find_collisions(used, solved), used.supports(best))

    def write(ids: list[int], solved: np.ndarray) -> None:
        columns = np.asarray(ids, dtype=np.intp)
        state[:, columns] = np.where(compiled.present[:, columns, None], solved, 0.0)

    placed: list[int] = []
    for members in groups:
        stage_results, ids, solved, fun, collisions, rests = solve(members, placed)
        results += stage_results
        write(ids, solved)
        kept.append((fun, collisions, rests))
        placed += members
    blocked = unreachable(compiled, state)
    owner = {i: g for g, members in enumerate(groups) for i in members}
    for g in sorted({owner[b.instance] for b in blocked}):
        members = groups[g]
        mine = set(members)
        # the others pinned where they are (the centre furniture too, where it is this group's: it anchors the room)
        others = [i for i in range(N) if i not in mine or i == centre]
        count = sum(b.instance in mine for b in blocked)
        for _ in range(RESOLVES):
            previous = state.copy()
            stage_results, ids, solved, fun, collisions, rests = solve(members, others)
            results += stage_results
            write(ids, solved)
            still = unreachable(compiled, state)
            now = sum(b.instance in mine for b in still)
            if now >= count:
                state[:] = previous
                continue
            count, blocked = now, still
            for h, (other_fun, other_collisions, other_rests) in enumerate(kept):  # the pairs with it are its own now
                kept[h] = (other_fun, [c for c in other_collisions
                                       if compiled.instances.index(c.a) not in mine
                                       and compiled.instances.index(c.b) not in mine], other_rests)
            kept[g] = (fun, collisions, rests)
            if not count:
                break
    for _, _, rests in kept:
        for k, items in enumerate(rests):
            supports[k].update(items)
    order = {node_id: i for i, node_id in enumerate(compiled.instances)}
    collisions = [c for _, group_collisions, _ in kept for c in group_collisions]
    collisions.sort(key=lambda c: (c.frame, *sorted((order[c.a], order[c.b]))))
    return results, state, supports, sum(fun for fun, _, _ in kept), collisions


def pin_rows(compiled: CompiledConstraints, pinned) -> dict[tuple[int, str], tuple[float, ...]]:
    """``pinned`` (see :func:`instantiate`) as ``(keyframe, id) -> (x, y, z, yaw, head)`` rows."""
    if not pinned:
        return {}
    if isinstance(pinned, dict):
        unknown = sorted(set(pinned) - set(compiled.instances))
        if unknown:
            raise SolverError(f"pinned {unknown[0]!r} is not an instance of the snippet")
    per_frame = [pinned] * compiled.n_frames if isinstance(pinned, dict) else list(pinned)
    if len(per_frame) != compiled.n_frames:
        raise SolverError(f"pinned poses for {len(per_frame)} keyframes, but the snippet has {compiled.n_frames}")
    rows = {}
    for k, poses in enumerate(per_frame):
        present = {node.id for node in compiled.keyframes[k].nodes}
        for node_id, pose in poses.items():
            if node_id not in present:
                if isinstance(pinned, dict):
                    continue  # one mapping for all keyframes: an instance pins where it is present
                raise SolverError(f"pinned {node_id!r} is not in keyframe {k + 1}")
            rows[(k, node_id)] = tuple(pose_row(pose).tolist())
    return rows


def find_collisions(problem: Problem, state: np.ndarray) -> list[Collision]:
    depth = problem.collision_depth(state[None], STAGE_3D)[0]
    worst: dict[tuple[int, int, int], float] = {}
    offset = 0
    for part in problem.band_pairs.parts:
        if part.width is not None:  # a passage between two fixtures: no overlap
            offset += len(part.frames)
            continue
        for m in range(len(part.frames)):
            d = depth[offset + m]
            if d > COLLISION_TOLERANCE:
                key = (int(part.frames[m]), *sorted((int(part.a[m]), int(part.b[m]))))
                worst[key] = max(worst.get(key, 0.0), float(d))
        offset += len(part.frames)
    names = problem.compiled.instances
    return [Collision(k, names[i], names[j], d) for (k, i, j), d in sorted(worst.items())]


def poses_from_state(compiled: CompiledConstraints, state: np.ndarray) -> tuple[dict, ...]:
    frames = []
    for k, frame in enumerate(compiled.keyframes):
        poses = {}
        for node in frame.nodes:
            i = compiled.instances.index(node.id)
            poses[node.id] = pose_from_row(state[k, i], compiled.categories[i].is_character)
        frames.append(poses)
    return tuple(frames)
