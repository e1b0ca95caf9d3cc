"""The two-stage instantiation (section 6.2): coarse 2D, then fine 3D; or the one-stage ablation.

``instantiate(compiled, ...)`` returns an :class:`Instantiation`: the best poses found, the final
cost, each stage's result, collisions and a per-constraint report. An unsatisfiable constraint set
is not an error: the result is the best effort, and the report says what is unmet.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from dataclasses import dataclass, field

import numpy as np

from constraints.compiler import CompiledConstraints, ConstraintInstance
from snippet.model import Snippet
from snippet.state import HEAD, YAW, X, Y, Z, pose_from_row, pose_row
from solver.backends import Callback, Progress, StageResult, get_backend, normalise_rng
from solver.decompose import independent_groups
from solver.errors import SolverError
from solver.problem import COLLISION_TOLERANCE, STAGE_2D, STAGE_3D, Problem, band_reach
from solver.reach import unreachable

DEFAULT_ITERATIONS = 2000
ITERATIONS_PER_VARIABLE = 20  # the least budget per variable of the fine stage, where it is more (budget)
SHARE_2D = 0.2  # of the iteration budget, in the two-stage pipeline
DECOMPOSE_FROM = 1000  # constraint instances: a snippet this large is solved group by group (instantiate)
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
                pinned=None, decompose: bool | None = None, workers: int | None = None) -> Instantiation:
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

    ``workers``: processes that solve the groups' fine stages side by side where they cannot meet (see
    :func:`_solve_groups`); None: one per core this process may use. The output is the same for any number.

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
                                                                  callback, _workers(workers))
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


def _workers(workers: int | None) -> int:
    """The processes :func:`_solve_groups` may use: ``workers``, or one per core this process may run on; 1 where
    processes cannot be forked (the workers inherit the compiled snippet rather than receive it: its closures do
    not pickle)."""
    if workers is not None and workers < 1:
        raise SolverError(f"workers must be at least 1, not {workers}")
    if "fork" not in multiprocessing.get_all_start_methods():
        return 1
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return workers


def _solve_groups(compiled: CompiledConstraints, groups: list[list[int]], solver, stages: int,
                  iterations: int | None, rng, callback, workers: int = 1):
    """Each independent group solved on its own, in order (the one with the room's centre furniture first, which
    anchors the room), with every instance of the groups before it pinned where it was put and only the pairs
    that a move of its own can change (:class:`Problem` without ``fixed_pairs``). Then each group with a walker
    where no way leads (:func:`solver.reach.unreachable`) is solved again with every other group pinned, up to
    :data:`RESOLVES` times, keeping the solve with the fewest such walks. Returns every solve's stage results, the
    whole snippet's state ``(F, N, 5)``, what each surface-bound item rests on, the sum of the kept solves' final
    costs and their collisions: every pair of instances that may collide is a pair of one solve (the later group's,
    or the one solved again), so no problem of the whole snippet is built.

    Two stages: the coarse stages run in order, each among the coarse results of the groups before it. Each fine
    stage keeps within :data:`NEAR` of its coarse result (the first group's, which anchors the room, excepted), so
    a group's fine stage can meet only the earlier groups whose regions come within reach of its own
    (:func:`_regions`): it is solved among their fine results alone, after them, and groups that cannot meet are
    solved side by side by ``workers`` processes. Each group draws from a random stream of its own (the first from
    ``rng`` itself, as it would alone), so the result is the same whichever process solves it and in what order."""
    spec, cats = compiled.spec, compiled.categories
    centre = next((i for i, c in enumerate(cats) if c.kind == "furniture" and c.name == spec.center), None)
    groups = sorted(groups, key=lambda members: (centre not in members, members[0]))
    F, N = compiled.n_frames, len(compiled.instances)
    state = np.zeros((F, N, 5))
    supports: list[dict[str, str]] = [{} for _ in range(F)]
    results: list[StageResult] = []
    kept: list[tuple[float, list[Collision], list[dict[str, str]]]] = []  # per group: cost, collisions, supports
    streams = [rng, *rng.spawn(len(groups))]  # group g > 0 draws from streams[g]; solves again from streams[-1]

    def pins_of(placed, where: np.ndarray):
        return {(k, compiled.instances[i]): tuple(float(where[k, i, c]) for c in (X, Y, Z, YAW, HEAD))
                for i in placed for k in range(F) if compiled.present[k, i]}

    def solve(members: list[int], placed: list[int], stream):
        """The constraints of ``members`` solved with ``placed`` pinned (the two may share the centre furniture):
        the stage results, the ids solved and their state, the cost, the collisions, the supports."""
        ids = sorted(set(placed) | set(members))
        problem = Problem(compiled.subset(ids, members), pinned=pins_of(placed, state), fixed_pairs=False)

        def near(whole: Problem, coarse: StageResult) -> Problem:
            """The fine stage's problem: each position of the group within ``NEAR`` of where the coarse stage put
            it, without the band pairs of pinned neighbours that cannot reach it there (their depth is 0 at every
            state it can take): a later group's moves no longer carry the far groups' pairs."""
            if not placed:
                return whole
            return whole.confine(coarse.x, NEAR)

        stage_results, best, used = _solve(problem, solver, stages, budget(problem, iterations), stream, callback,
                                           fine=near)
        solved = used.decode(best[None])[0]
        return (stage_results, ids, solved, float(used.cost(best[None], 1.0, STAGE_3D)[0]),
                find_collisions(used, solved), used.supports(best))

    def write(ids: list[int], solved: np.ndarray, only=None) -> None:
        if only is not None:  # the columns of ``only`` among ``ids``
            solved = solved[:, [ids.index(i) for i in only]]
            ids = only
        columns = np.asarray(ids, dtype=np.intp)
        state[:, columns] = np.where(compiled.present[:, columns, None], solved, 0.0)

    if stages == 2:
        for fun, collisions, rests, stage_results, ids, solved in _coarse_then_fine(
                compiled, groups, solver, iterations, streams, callback, workers, pins_of):
            results += stage_results
            kept.append((fun, collisions, rests))
            write(ids, solved, groups[len(kept) - 1])
    else:  # one stage: each group in turn among the results of the groups before it
        placed: list[int] = []
        for g, members in enumerate(groups):
            stage_results, ids, solved, fun, collisions, rests = solve(members, placed, streams[g])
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
            stage_results, ids, solved, fun, collisions, rests = solve(members, others, streams[-1])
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


@dataclass
class _FineTask:
    """What one group's fine stage needs, all of it picklable (:func:`_fine`): its members, the earlier groups
    whose regions reach its own and the ids of the problem (members and those neighbours), the neighbours' pins, its
    coarse result, its budget and its random stream."""

    group: int
    members: list[int]
    ids: list[int]
    pins: dict
    coarse_x: np.ndarray
    population: np.ndarray
    iterations: int
    rng: np.random.Generator
    confine: bool  # within NEAR of the coarse result, among pinned neighbours (every group but the first)
    after: list[int]  # the earlier groups it can meet, whose fine results it is solved among
    layout: list[tuple]  # the coarse problem's parameters (role, bounds), which the fine problem's must be


_SHARED: dict = {}  # the compiled snippet and the backend, for the forked workers of _coarse_then_fine


def _coarse_then_fine(compiled, groups, solver, iterations, streams, callback, workers, pins_of):
    """The two-stage solve of :func:`_solve_groups`: yields, per group in order, (final cost, collisions, supports,
    stage results, ids of its problem, their state). With more than one worker the coarse stages go on here while
    the fine stages whose earlier neighbours are finished run in forked processes."""
    F, N = compiled.n_frames, len(compiled.instances)
    margin = compiled.spec.passage_width()
    coarse_state, final = np.zeros((F, N, 5)), np.zeros((F, N, 5))
    coarse_results: list[StageResult] = []
    regions: list[np.ndarray] = []
    done: dict[int, tuple] = {}
    waiting: list[_FineTask] = []

    def ready(task: _FineTask) -> _FineTask:
        """The task, with the instances of its earlier neighbours that can meet its region pinned where their fine
        stages put them (the others cannot meet it: their pairs cost nothing at any state it may take)."""
        near = _within_reach(compiled, [i for h in task.after for i in groups[h]], final, regions[task.group], margin)
        task.ids = sorted(set(near) | set(task.members))
        task.pins = pins_of(near, final)
        return task

    def finished(g: int, outcome) -> None:
        done[g] = outcome
        stage_results, ids, solved = outcome[3], outcome[4], outcome[5]
        mine = [ids.index(i) for i in groups[g]]
        final[:, groups[g]] = np.where(compiled.present[:, groups[g], None], solved[:, mine], 0.0)
        if callback is not None and workers > 1:  # (a worker's own progress is not seen)
            last = stage_results[-1]
            callback(Progress(STAGE_3D, last.nit, last.nit, last.fun))

    def startable() -> list[_FineTask]:
        out = [t for t in waiting if all(h in done for h in t.after)]
        for t in out:
            waiting.remove(t)
        return out

    _SHARED.update(compiled=compiled, solver=solver, callback=callback if workers == 1 else None)
    pool = None
    running: dict = {}
    if workers > 1:
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

        pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("fork"))

    def collect(block: bool) -> None:
        """Finished fine stages taken in (at least one of those running, with ``block``), in group order."""
        if not running:
            return
        complete, _ = wait(running, timeout=None if block else 0, return_when=FIRST_COMPLETED)
        for future in sorted(complete, key=lambda f: running[f]):
            finished(running.pop(future), future.result())

    try:
        placed: list[int] = []
        for g, members in enumerate(groups):  # the coarse stages, in order, each among the earlier coarse results
            ids = sorted(set(placed) | set(members))
            problem = Problem(compiled.subset(ids, members), pinned=pins_of(placed, coarse_state), fixed_pairs=False)
            n = budget(problem, iterations)
            n2 = max(int(n * SHARE_2D), 1)
            coarse = solver.minimize(problem, STAGE_2D, iterations=n2, rng=streams[g], lambda_start=2.0,
                                     callback=callback)
            coarse_results.append(coarse)
            solved = problem.decode(coarse.x[None])[0]
            mine = [ids.index(i) for i in members]
            coarse_state[:, members] = np.where(compiled.present[:, members, None], solved[:, mine], 0.0)
            regions.append(_regions(problem, members, ids, coarse.x, NEAR if placed else None))
            # the fine stage meets only the earlier groups whose regions come within reach of its own
            after = [h for h in range(g) if _meet(regions[h], regions[g], margin)]
            waiting.append(_FineTask(g, members, [], {}, coarse.x, coarse.population, n - n2, streams[g],
                                     bool(placed), after, [(d.role, d.lo, d.hi) for d in problem.dims]))
            placed += members
            if pool is not None:  # what can start now, while the next coarse stage is solved here
                collect(block=False)
                for task in startable():
                    running[pool.submit(_fine, ready(task))] = task.group
        while waiting or running:
            if pool is None:
                for task in startable():  # in order: every group's earlier neighbours before it
                    finished(task.group, _fine(ready(task)))
                continue
            for task in startable():
                running[pool.submit(_fine, ready(task))] = task.group
            collect(block=True)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
        _SHARED.clear()
    for g in range(len(groups)):
        fun, collisions, rests, stage_results, ids, solved = done[g]
        yield fun, collisions, rests, [coarse_results[g], *stage_results], ids, solved


def _within_reach(compiled, candidates: list[int], final: np.ndarray, region: np.ndarray, margin: float) -> list[int]:
    """Those of ``candidates`` (instances placed where ``final`` says) whose bands come within ``margin`` of the
    region (:func:`_regions`) of some member in a keyframe, with what they hang on (a sitter's chair)."""
    out: set[int] = set()
    for i in candidates:
        for k in np.flatnonzero(compiled.present[:, i]).tolist():
            boxes = region[k][~np.isnan(region[k, :, 0])]
            if not len(boxes):
                continue
            x, y = final[k, i, X], final[k, i, Y]
            gap = np.hypot(np.maximum(np.maximum(boxes[:, 0] - x, x - boxes[:, 2]), 0.0),
                           np.maximum(np.maximum(boxes[:, 1] - y, y - boxes[:, 3]), 0.0))
            if (gap <= band_reach(compiled.category(k, i)) + margin + 1e-6).any():
                out.add(i)
                break
    parents: dict[int, set[int]] = {}
    index = {node_id: i for i, node_id in enumerate(compiled.instances)}
    for a in compiled.attachments:
        parents.setdefault(index[a.child], set()).add(index[a.parent])
    allowed = set(candidates)
    stack = list(out)
    while stack:  # an attachment's parent comes with its child
        for parent in parents.get(stack.pop(), ()):
            if parent in allowed and parent not in out:
                out.add(parent)
                stack.append(parent)
    return sorted(out)


def _fine(task: _FineTask):
    """One group's fine stage and polish, among the fine results of the earlier groups it can meet (``task.pins``):
    (final cost, collisions, supports, its stage results, the ids of its problem, their state)."""
    compiled, solver, callback = _SHARED["compiled"], _SHARED["solver"], _SHARED["callback"]
    problem = Problem(compiled.subset(task.ids, task.members), pinned=task.pins, fixed_pairs=False, anchored=False) \
        if task.confine else Problem(compiled.subset(task.ids, task.members), fixed_pairs=False)
    if [(d.role, d.lo, d.hi) for d in problem.dims] != task.layout:  # (the same instances move, within the same room)
        raise SolverError(f"group {task.group}: its fine problem's parameters are not its coarse problem's")
    if task.confine:
        problem = problem.confine(task.coarse_x, NEAR)
    population = problem.clip(task.population)
    start = problem.orient_greedily(population)
    fine = solver.minimize(problem, STAGE_3D, iterations=task.iterations, rng=task.rng, x0=start, lambda_start=1.0,
                           callback=callback)
    best = fine.x if fine.extra.get("finished") else problem.finish(fine.x)
    solved = problem.decode(best[None])[0]
    return (float(problem.cost(best[None], 1.0, STAGE_3D)[0]), find_collisions(problem, solved),
            problem.supports(best), [fine], task.ids, solved)


def _regions(problem: Problem, members: list[int], ids: list[int], x: np.ndarray, near: float | None) -> np.ndarray:
    """``(F, M, 4)``: per keyframe and member, the box (x0, y0, x1, y1) that its bands keep within while each position
    keeps within ``near`` of its value in ``x`` (Problem.confine); infinite where that is not known (an item that may
    rest on several tops) or where nothing is confined (``near`` None); nan where the member is not in the
    keyframe."""
    F = problem.n_frames
    out = np.tile(np.array([-np.inf, -np.inf, np.inf, np.inf]), (F, len(members), 1))
    if near is None:
        return out
    for m, i in enumerate(members):
        at = ids.index(i)
        for k in range(F):
            if not problem.compiled.present[k, at]:
                out[k, m] = np.nan  # absent: meets nothing
                continue
            found = problem._box(k, at, x, near)
            if found is None:
                continue
            (x0, y0, x1, y1), extra = found
            reach = band_reach(problem.compiled.category(k, at)) + extra
            out[k, m] = (x0 - reach, y0 - reach, x1 + reach, y1 + reach)
    return out


def _meet(a: np.ndarray, b: np.ndarray, margin: float) -> bool:
    """Whether two groups' regions (:func:`_regions`) come within ``margin`` of each other in some keyframe (a
    passage's width: two fixtures nearer than that cost, even apart)."""
    for k in range(a.shape[0]):
        boxes_a, boxes_b = a[k][~np.isnan(a[k, :, 0])][:, None], b[k][~np.isnan(b[k, :, 0])][None, :]
        apart = ((boxes_a[..., 0] - boxes_b[..., 2] > margin) | (boxes_b[..., 0] - boxes_a[..., 2] > margin)
                 | (boxes_a[..., 1] - boxes_b[..., 3] > margin) | (boxes_b[..., 1] - boxes_a[..., 3] > margin))
        if not apart.all():
            return True
    return False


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
