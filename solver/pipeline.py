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
from snippet.state import pose_from_row, pose_row
from solver.backends import Callback, StageResult, get_backend, normalise_rng
from solver.errors import SolverError
from solver.problem import COLLISION_TOLERANCE, STAGE_2D, STAGE_3D, Problem

DEFAULT_ITERATIONS = 2000
SHARE_2D = 0.2  # of the iteration budget, in the two-stage pipeline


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


def instantiate(compiled: CompiledConstraints, *, backend: str = "anneal", stages: int = 2, seed: int | None = 0,
                iterations: int = DEFAULT_ITERATIONS, options: dict | None = None,
                callback: Callback | None = None, label: str = "", source: str | None = None,
                pinned=None) -> Instantiation:
    """Place and pose every instance of every keyframe.

    ``pinned``: poses that stay exactly as given (real instances, section 7.4; the player's character,
    section 7.3): one mapping ``instance id -> Pose`` for every keyframe the instance is in, or a sequence
    of such mappings, one per keyframe.
    """
    if stages not in (1, 2):
        raise SolverError(f"stages must be 1 or 2, not {stages}")
    if iterations < 2:
        raise SolverError(f"iterations must be at least 2, not {iterations}")
    started = time.perf_counter()
    solver = get_backend(backend, **(options or {}))
    rng = normalise_rng(seed)
    problem = Problem(compiled, pinned=pin_rows(compiled, pinned))
    results = []
    if stages == 2:
        n2 = max(int(iterations * SHARE_2D), 1)
        coarse = solver.minimize(problem, STAGE_2D, iterations=n2, rng=rng, lambda_start=2.0, callback=callback)
        results.append(coarse)
        # orientations were not part of the 2D stage: give the fine stage greedy ones to start from
        start = problem.orient_greedily(coarse.population)
        fine = solver.minimize(problem, STAGE_3D, iterations=iterations - n2, rng=rng, x0=start,
                               lambda_start=1.0, callback=callback)
        results.append(fine)
    else:  # the ablation of Fig. 9: straight to 3D, with the same relaxation schedule
        results.append(solver.minimize(problem, STAGE_3D, iterations=iterations, rng=rng, lambda_start=2.0,
                                       callback=callback))
    # the same local polish after every backend: small turns and shifts, one variable at a time
    best = problem.polish(results[-1].x)
    best = problem.polish(best, seek=True)  # then toward each term's tolerance (see Problem.polish)
    state = problem.decode(best[None])[0]
    fun = float(problem.cost(best[None], 1.0, STAGE_3D)[0])
    report = [ConstraintReport(c, cost, ok) for c, cost, ok in compiled.report(state)]  # each template's tolerance
    collisions = find_collisions(problem, state)
    snippet = Snippet(label, compiled.spec.venue, compiled.keyframes, poses_from_state(compiled, state), source)
    return Instantiation(snippet, fun, results, report, collisions, time.perf_counter() - started, backend,
                         seed if isinstance(seed, int) else None, stages, problem.supports(best))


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
