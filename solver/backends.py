"""Minimisation backends behind one interface, registered by name.

A backend sees a :class:`~solver.problem.Problem` and a stage, not the graph, and of the spec only
which instances are furniture (the moves turn furniture). Every backend takes one ``rng`` (a seed or a
``numpy.random.Generator``), one budget in iterations (never wall time, so results do not depend on
the machine), an optional start population (the scipy backends start from its first state) and one
callback signature, and returns a :class:`StageResult`. ``anneal`` is the paper's solver: its
acceptance is :class:`solver.metropolis.Metropolis` (Eq. 8-9); the scipy backends optimise the
final objective (λ = 1) with scipy's own acceptance tests.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from snippet.state import YAW as YAW_COL
from snippet.state import X as X_COL
from snippet.state import Y as Y_COL
from solver import beside as _beside
from solver.beside import Beside, second_core
from solver.errors import SolverError
from solver.metropolis import Metropolis
from solver.problem import STAGE_2D, Problem


@dataclass
class Progress:
    """What a callback receives: return True from the callback to stop early."""

    stage: str
    iteration: int
    iterations: int
    best: float
    temperature: float | None = None
    lam: float | None = None


Callback = Callable[[Progress], bool | None]


@dataclass
class StageResult:
    """One stage's outcome, in the spirit of scipy's ``OptimizeResult``."""

    x: np.ndarray  # best parameter vector found
    fun: float  # its cost under the stage's final objective (λ = 1)
    nit: int
    nfev: int  # states evaluated
    history: np.ndarray  # best cost after each iteration
    stop_reason: str
    population: np.ndarray = None  # final states of all chains, to start the next stage from
    backend: str = ""
    stage: str = ""
    extra: dict = field(default_factory=dict)
    poses: np.ndarray = None  # x decoded: (F, N, 5)
    report: list = field(default_factory=list)  # (constraint instance, cost, satisfied) for the stage's kinds

    @property
    def success(self) -> bool:
        return self.stop_reason in ("budget", "converged", "met", "callback")

    @property
    def message(self) -> str:
        return {"budget": "iteration budget spent", "converged": "every constraint met, nothing colliding",
                "met": "every constraint met after the polish, nothing colliding",
                "callback": "stopped by the callback"}.get(self.stop_reason, self.stop_reason)

    def finish(self, problem: Problem) -> StageResult:
        """Fill in the poses and the per-constraint report of the best state (the same for every backend)."""
        self.poses = problem.decode(self.x[None])[0]
        self.report = problem.stage_report(self.poses, self.stage)
        return self


def normalise_rng(rng) -> np.random.Generator:
    """One place that turns a seed (int, None) or a Generator into a Generator."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or isinstance(rng, int | np.integer):
        return np.random.default_rng(rng)
    raise SolverError(f"rng must be an integer seed or a numpy Generator, not {type(rng).__name__}")


class _Stopped(Exception):
    """Raised inside a scipy objective to end its run when the callback asks to stop."""


def _poll(callback, counter: dict, progress: Progress, every: int = 50) -> None:
    """Between a scipy backend's own iterations, ask the callback every ``every`` evaluations."""
    counter["polls"] = counter.get("polls", 0) + 1
    if callback is not None and counter["polls"] % every == 0 and callback(progress):
        raise _Stopped


BACKENDS: dict[str, type[Backend]] = {}


def register(cls):
    BACKENDS[cls.name] = cls
    return cls


def get_backend(name: str, **options) -> Backend:
    """The backend registered as ``name``, configured with ``options``.

    >>> get_backend("annealing")
    Traceback (most recent call last):
    ...
    solver.errors.SolverError: unknown backend 'annealing'; valid: anneal, basinhopping, dual_annealing
    """
    if name not in BACKENDS:
        raise SolverError(f"unknown backend {name!r}; valid: {', '.join(sorted(BACKENDS))}")
    return BACKENDS[name](**options)


class Backend:
    name = ""
    defaults: dict = {}

    def __init__(self, **options):
        unknown = sorted(set(options) - set(self.defaults))
        if unknown:
            warnings.warn(f"backend {self.name!r} ignores option(s) {', '.join(unknown)}; it takes "
                          f"{', '.join(sorted(self.defaults)) or 'none'}", stacklevel=2)
        self.options = {**self.defaults, **{k: v for k, v in options.items() if k in self.defaults}}

    def minimize(self, problem: Problem, stage: str, *, iterations: int, rng, x0: np.ndarray | None = None,
                 lambda_start: float = 1.0, callback: Callback | None = None) -> StageResult:
        raise NotImplementedError


def _active_dims(problem: Problem, stage: str) -> np.ndarray:
    roles = ("x", "y", "sx", "sy", "surface") if stage == STAGE_2D else None
    return np.array([i for i, d in enumerate(problem.dims) if roles is None or d.role in roles], dtype=np.intp)


def _wrap(angle):
    """Angles into [-π, π)."""
    return (angle + np.pi) % (2 * np.pi) - np.pi


class _Moves:
    """Proposals (section 6.2): each moves one variable, the same one in every chain, in one way.

    A move is one of: ``position`` (p -> p + λδp; for an item on a surface, its place on it), ``jump``
    (an item to another surface), ``yaw`` (θ -> θ + δθ; a body turn for a character), ``head`` (a head
    turn), ``place`` (a position and the yaw that faces a constraint partner from there: a mirror moved
    in front of its chair, turned to it), and ``carry``, added to a furniture's position, yaw or place
    move, which keeps the items lying on it where they are in the world (a turned mirror station keeps
    the tools within the barber's reach), and ``group``: a furniture translated and turned about its
    position together with the characters standing at it (:meth:`Problem.group`: a barber chair, its
    customer and the barbers at the customer's head), who keep their places and turns relative to it, as
    what lies on it or sits in it already does; one piece at a time cannot move such a cluster without
    breaking the constraints that hold it together. A furniture with such a group picks it with
    probability ``group`` (so runs with none draw the same numbers as before). In the fine stage
    position moves have probability 0.2 and rotations 0.8, a character's rotations body 0.7 / head 0.3
    (section 6.2.2); in the coarse stage positions move, and furniture also turns (0.3): position
    constraints are measured on its boundary and sides.

    Within a move, a share ``guided`` of the chains make a data-driven proposal: a position jumps next
    to a constraint partner (half of the time in front of it) or steps toward it, a body or head turns
    to face one. A variable that places others (a chair its sitter) has their partners too. These
    shorten the search; acceptance stays Eq. 9's (:meth:`Metropolis.accept`), with no Hastings
    correction for these asymmetric proposals: a search heuristic, not an exact sampler.
    """

    # the pose columns each move can change, as Problem.local knows them
    TERMS = {"position": "position", "yaw": "yaw", "head": "head", "jump": "all", "hop": "position", "place": "all",
             "wall": "all", "group": "group"}

    def __init__(self, problem: Problem, stage: str, step: float, angle_step: float, guided: float = 0.3,
                 place: float = 0.25, carry: float = 0.5, group: float = 0.2):
        self.problem, self.stage = problem, stage
        self.step, self.angle_step, self.guided, self.place, self.carry = step, angle_step, guided, place, carry
        self.group = group
        self.movable = problem.movable(stage)
        cats = problem.compiled.categories
        self.params = [var.params for var in problem.variables]
        self.furniture = [cats[var.instance].kind == "furniture" and "yaw" in var.params for var in problem.variables]
        # what a constraint places in the room (against a wall) may also jump to a fresh place along the walls
        self.walled = [bool(problem.walled[var.instance]) and {"x", "y", "yaw"} <= var.params.keys()
                       and bool(problem.walls.segments) for var in problem.variables]
        # items that may lie on a free furniture, for carry moves
        self.children = [problem.children(vi) if self.furniture[vi] and "x" in var.params else []
                         for vi, var in enumerate(problem.variables)]
        # partners: for each variable, (frames, own instances, partner instances, reaches) of its constraints
        self.partners = []
        for rows in problem.partners():
            table = np.array(rows, dtype=float).reshape(-1, 5)
            self.partners.append((table[:, 0].astype(np.intp), table[:, 1].astype(np.intp),
                                  table[:, 2].astype(np.intp), table[:, 3].copy(), table[:, 4].astype(np.intp)))
        self.outlines = problem.outlines
        # the characters a group move of each furniture carries along
        self.groups = [problem.group(vi) if self.furniture[vi] else [] for vi in range(len(problem.variables))]

    def pick(self, rng: np.random.Generator, vi: int) -> tuple[str, bool]:
        """A move for variable ``vi``: its name, and whether it carries the items lying on the variable."""
        params = self.params[vi]
        has_position = "x" in params or "sx" in params
        if self.groups[vi] and rng.random() < self.group:
            return "group", False
        if self.stage == STAGE_2D:
            move = "yaw" if self.furniture[vi] and rng.random() < 0.3 else "position"
        elif has_position and rng.random() < 0.2:
            move = "position"
        else:  # (an item lying square on a top has no yaw of its own, nor has a character lying in bed)
            move = "head" if "head" in params and rng.random() < 0.3 else "yaw" if "yaw" in params else \
                "position" if has_position else "head"
        if move in ("position", "yaw") and self.walled[vi] and rng.random() < 0.5:
            move = "wall"
        if move == "position":
            if "surface" in params and rng.random() < 0.25:
                move = "jump"
            elif "sx" in params and rng.random() < 0.1:
                move = "hop"  # anywhere on its top: out of a crowded corner that small steps cannot leave
            elif ("x" in params and "yaw" in params and len(self.partners[vi][0])
                  and rng.random() < self.place):
                move = "place"
        carry = bool(self.children[vi]) and move != "head" and rng.random() < self.carry
        return move, carry

    def terms(self, move: str, carry: bool) -> str:
        """Which of :meth:`Problem.local`'s term sets a move needs."""
        return "all" if carry else self.TERMS[move]

    def propose(self, X: np.ndarray, rng: np.random.Generator, lam: float, state: np.ndarray | None = None,
                vi: int | None = None, move: tuple[str, bool] | None = None) -> np.ndarray:
        """One move of one variable in every row of ``X`` (random when ``vi`` and ``move`` are not given);
        ``state`` is ``X`` decoded, when the caller has it."""
        if len(self.movable) == 0:
            return X.copy()
        if vi is None:
            vi = int(self.movable[rng.integers(len(self.movable))])
        if move is None:
            move = self.pick(rng, vi)
        if state is None:
            state = self.problem.decode(X)
        name, carry = move
        new = X.copy()
        B = len(X)
        p = self.params[vi]
        problem = self.problem
        guided = rng.random(B) < self.guided if len(self.partners[vi][0]) else None
        if guided is not None and not guided.any():
            guided = None
        if name == "position" and "x" in p:
            columns = [p["x"], p["y"]]
            values = X[:, columns] + rng.normal(0.0, self.step * lam, size=(B, 2))
            if guided is not None:
                wx, wy, _, _ = self._near_partner(state, rng, vi, B, approach=True)
                values[guided, 0], values[guided, 1] = wx[guided], wy[guided]
            values = np.clip(values, problem.lower[columns], problem.upper[columns])
            off = ~problem.inside_floor(values[:, 0], values[:, 1])  # into an outline's notch: it stays put
            values[off] = X[np.ix_(off, columns)]
            new[:, columns] = values
        elif name == "position":  # an item on a surface: its local coordinates in [-1, 1]
            columns = [p["sx"], p["sy"]]
            values = X[:, columns] + rng.normal(0.0, 2.0 * self.step * lam, size=(B, 2))
            if guided is not None:
                wx, wy, _, _ = self._near_partner(state, rng, vi, B, approach=True)
                frame = problem.variables[vi].frames[0]
                parent = state[np.arange(B), frame, problem.chosen_parent(vi, X)]
                sx, sy = problem.surface_coordinates(vi, X, wx, wy, parent)
                values[guided, 0], values[guided, 1] = sx[guided], sy[guided]
            new[:, columns] = np.clip(values, -1.0, 1.0)
        elif name == "hop":  # a fresh place on the same top
            new[:, p["sx"]] = rng.uniform(-1.0, 1.0, size=B)
            new[:, p["sy"]] = rng.uniform(-1.0, 1.0, size=B)
        elif name == "jump":
            new[:, p["surface"]] = rng.integers(0, len(problem.variables[vi].candidates), size=B) + 0.5
            new[:, p["sx"]] = rng.uniform(-1.0, 1.0, size=B)
            new[:, p["sy"]] = rng.uniform(-1.0, 1.0, size=B)
        elif name == "wall":
            var = problem.variables[vi]
            here = state[:, var.frames[0], var.instance]
            x, y, yaw = problem.wall_move(rng, var.instance, B, here=(here[:, X_COL], here[:, Y_COL]),
                                          step=self.step * lam)
            columns = [p["x"], p["y"]]
            new[:, columns] = np.clip(np.stack([x, y], axis=1), problem.lower[columns], problem.upper[columns])
            new[:, p["yaw"]] = yaw
        elif name == "group":
            self._group(X, new, rng, vi, lam)
        elif name == "place":
            wx, wy, target, _ = self._near_partner(state, rng, vi, B)
            columns = [p["x"], p["y"]]
            new[:, columns] = np.clip(np.stack([wx, wy], axis=1), problem.lower[columns], problem.upper[columns])
            if self.stage != STAGE_2D or self.furniture[vi]:  # (in 2D a character has no yaw yet)
                facing = np.arctan2(target[:, Y_COL] - new[:, p["y"]], target[:, X_COL] - new[:, p["x"]])
                new[:, p["yaw"]] = _wrap(facing + rng.normal(0.0, 0.1, size=B))
        else:  # a turn of the body (or object) or of the head
            column = p[name]
            angle = rng.normal(0.0, self.angle_step * lam * (0.5 if name == "head" else 1.0), size=B)
            wild = rng.random(B) < 0.1  # now and then a fresh direction, to leave a wrong basin
            if wild.any():
                angle[wild] = rng.uniform(-np.pi, np.pi, size=int(wild.sum()))
            values = X[:, column] + angle
            if guided is not None:
                _, _, target, me = self._near_partner(state, rng, vi, B)
                facing = np.arctan2(target[:, Y_COL] - me[:, Y_COL], target[:, X_COL] - me[:, X_COL])
                facing += rng.normal(0.0, 0.1, size=B)
                # parameters may be relative to a parent's yaw: turn by the difference to the wanted world yaw
                wanted = X[:, column] + facing - me[:, YAW_COL] if name == "yaw" else facing - me[:, YAW_COL]
                values[guided] = wanted[guided]
            if name == "head":
                new[:, column] = np.clip(values, problem.lower[column], problem.upper[column])
            else:
                new[:, column] = _wrap(values)
        if carry:
            self._carry(X, new, state, vi)
        return new

    def _near_partner(self, state, rng, vi, B, approach=False):
        """Per chain, a random constraint partner of ``vi``: a wanted position within reach of it, the
        partner's pose and the variable's own pose, in the partner's keyframe. Where the constraint
        measures to the partner's boundary or one of its sides, the position lies just outside a random
        point of that outline (within the target distance, facing it); otherwise half of the time in front
        of the partner (where one stands to face what faces one), else in any direction. With
        ``approach``, a third of the wanted positions are a step from the own position toward the partner
        instead: a small move that keeps the rest of the arrangement (two seated guests drawing their
        chairs closer to talk)."""
        frames, owners, others, reaches, lines = self.partners[vi]
        pick = (rng.random(B) * len(frames)).astype(np.intp)
        frame = frames[pick]
        rows = np.arange(B)
        target = state[rows, frame, others[pick]]
        me = state[rows, frame, owners[pick]]
        direction = np.where(rng.random(B) < 0.5, target[:, YAW_COL] + rng.normal(0.0, 0.6, size=B),
                             rng.uniform(-np.pi, np.pi, size=B))
        radius = reaches[pick] * rng.uniform(0.5, 1.0, size=B)
        wx, wy = target[:, X_COL] + radius * np.cos(direction), target[:, Y_COL] + radius * np.sin(direction)
        line = lines[pick]
        for o in np.unique(line[line >= 0]):
            hit = np.flatnonzero(line == o)
            a, d, normal, share, D = self.outlines[o]
            segment = np.minimum(np.searchsorted(share, rng.random(len(hit))), len(a) - 1)
            along = rng.random(len(hit))[:, None]
            out = max(D, 0.05) * rng.uniform(0.3, 1.0, size=len(hit))[:, None]
            local = a[segment] + along * d[segment] + out * normal[segment]
            yaw = target[hit, YAW_COL]
            cos, sin = np.cos(yaw), np.sin(yaw)
            wx[hit] = target[hit, X_COL] + cos * local[:, 0] - sin * local[:, 1]
            wy[hit] = target[hit, Y_COL] + sin * local[:, 0] + cos * local[:, 1]
        if approach:
            closer = rng.random(B) < 1 / 3
            step = rng.uniform(0.05, 0.5, size=B)
            wx = np.where(closer, me[:, X_COL] + step * (target[:, X_COL] - me[:, X_COL]), wx)
            wy = np.where(closer, me[:, Y_COL] + step * (target[:, Y_COL] - me[:, Y_COL]), wy)
        return wx, wy, target, me

    def _group(self, X, new, rng, vi, lam):
        """Furniture ``vi`` shifted and (in half of the chains) turned about its position, the characters
        of its group moved rigidly with it: the same shift, the same turn about the furniture's position,
        their body turned by as much (in the fine stage: in the coarse one a character has no yaw yet)."""
        problem = self.problem
        B = len(X)
        p = self.params[vi]
        x0, y0 = X[:, p["x"]], X[:, p["y"]]
        shift = rng.normal(0.0, self.step * lam, size=(B, 2))
        turn = rng.normal(0.0, self.angle_step * lam, size=B) * (rng.random(B) < 0.5)
        columns = [p["x"], p["y"]]
        new[:, columns] = np.clip(np.stack([x0, y0], axis=1) + shift, problem.lower[columns], problem.upper[columns])
        new[:, p["yaw"]] = _wrap(X[:, p["yaw"]] + turn)
        cos, sin = np.cos(turn), np.sin(turn)
        for member in self.groups[vi]:
            q = self.params[member]
            dx, dy = X[:, q["x"]] - x0, X[:, q["y"]] - y0
            moved = np.stack([x0 + shift[:, 0] + cos * dx - sin * dy, y0 + shift[:, 1] + sin * dx + cos * dy], axis=1)
            columns = [q["x"], q["y"]]
            new[:, columns] = np.clip(moved, problem.lower[columns], problem.upper[columns])
            if "yaw" in q and self.stage != STAGE_2D:
                new[:, q["yaw"]] = _wrap(X[:, q["yaw"]] + turn)

    def _carry(self, X, new, state, vi):
        """Items lying on furniture ``vi`` keep their world positions as it moves (clipped to its top)."""
        problem = self.problem
        p = self.params[vi]
        instance = problem.variables[vi].instance
        pose = np.zeros((len(X), 5))
        pose[:, X_COL], pose[:, Y_COL], pose[:, YAW_COL] = new[:, p["x"]], new[:, p["y"]], new[:, p["yaw"]]
        for child in self.children[vi]:
            on = problem.chosen_parent(child, X) == instance
            if not on.any():
                continue
            var = problem.variables[child]
            here = state[:, var.frames[0], var.instance]
            sx, sy = problem.surface_coordinates(child, X, here[:, X_COL], here[:, Y_COL], pose)
            new[on, var.params["sx"]] = sx[on]
            new[on, var.params["sy"]] = sy[on]


@register
class SimulatedAnnealing(Backend):
    """Simulated annealing with Metropolis-Hastings acceptance (Eq. 8-9) and progressive relaxation.

    The temperature decays geometrically from ``t_start`` to ``t_end`` over the budget. The schedule is
    cut into ``phases`` at temperature thresholds; λ goes from ``lambda_start`` down to 1 evenly across
    the phase changes and scales the move ranges; each phase starts where the previous one ended, at its
    final temperature (section 6.2.1). ``chains`` independent chains run side by side on one batched
    cost evaluation; the best state of the final phase over all chains is returned, not the last.

    Every ``resample`` iterations the worse half of the chains restart from copies of the better half
    (a selection step, as in population annealing), which concentrates the budget on promising states.

    Each iteration moves one variable in one way (:class:`_Moves`), the same in every chain, so only the
    constraint instances and collider pairs that move can change are evaluated, on the pose rows it
    changes: C' = C - local(X) + local(X'). Every term of every chain's current state is kept, so
    local(X) is read rather than evaluated, and the kept terms also say which constraints of the best
    state are unmet. Over an iteration budget this is the paper's one-instance-per-proposal scheme.
    Which variable: with probability ``focus`` one drawn in proportion to the cost of the terms it can
    change (averaged over the chains at every selection step), else one drawn uniformly, so the budget
    goes where constraints are unmet.

    The evaluations are small and cost about the same for one candidate or several, so each chain
    draws ``tries`` candidate moves of that variable in the same batch and proposes one of them, picked
    with probability proportional to exp(-C'/t) (the Boltzmann weights of Eq. 8,
    :meth:`Metropolis.choose`); Eq. 9 then accepts or rejects it (:meth:`Metropolis.accept`). This is a
    multiple-try proposal: at a high temperature the pick is nearly uniform, at a low one nearly the
    best candidate.

    The search stops when every constraint is within tolerance and nothing collides (checked on the
    best state every 25th iteration, when it improved since the last check, and at once when its cost is
    0). In the fine stage's final phase, at such a check and at most every ``polish_every`` iterations,
    a best state that is not there yet gets the pipeline's local polish (small turns and shifts,
    :meth:`Problem.polish`) on the variables of its unmet terms only, and the worst chain continues from
    the result if it is better: the last few degrees and centimetres are where random moves are slowest.

    The budget rule (early stop): in the fine stage's final phase, after ``finish_every`` iterations and then
    ``finish_every`` more after the last try (or ``finish_growth`` times as many as at it, where that is more),
    the best state gets the pipeline's whole polish
    (:meth:`Problem.finish`) where it has fewer unmet terms than at the last try; where the polished state meets
    every term, the stage stops there (``stop_reason`` "met") and returns it, marked ``extra["finished"]`` so
    that the pipeline does not polish it again. The annealing goes on lowering a cost whose terms are all met
    long before the budget is spent; the polish meets the last few. (A try costs about as much as a few hundred
    iterations of a large problem; on the 10-table, 40-keyframe dinner service tries every 200 iterations cost
    less and met more than tries after 200, 400, 800, ... iterations, measured side by side.)

    The cap on the tries: a failed try changes nothing of the search (its polished state is dropped), so it is
    pure cost, and a stage that never meets everything paid for every one (a 4-table, 10-keyframe dinner
    service tried 3 and 6 times in its two solves, 0.9 s each, and took 27-30 CPU s against 20-22 without the
    rule). A stage stops trying after ``finish_tries`` tries, or after a try whose polish still leaves more than
    ``finish_left`` terms unmet: then it is far from meeting, and the annealing's last iterations rarely close
    that. (Measured on the 10-table, 40-keyframe service: each of the seven groups that stopped met at its
    first, second or third try, and where that came after failed ones, each of those had left one or two
    terms unmet; the three groups that never met left three at their first try and went on trying up to seven
    times; the 4 x 10 service's first tries left four and seven.) Where the stop comes within the cap the
    result is the same as without it.

    The tries beside the annealing (:class:`_Tries`): where the machine has a second core and the stage at least
    :data:`solver.beside.BESIDE_FROM` variables, each try is worked out in a forked process while the annealing goes
    on, and a try that meets every term ends the stage as it was when that try was due (its iterations, chains,
    evaluations and generator): the same result, without the failed tries' time (the 10-table, 40-keyframe
    service's ten failed tries, about 6 of its 60-70 s, go to the second core). Only the callback sees more: the
    annealing goes on, and reports its iterations, until the try that met is in.
    """

    name = "anneal"
    defaults = {"chains": 16, "t_start": 0.5, "t_end": 1e-3, "phases": 3, "step": 0.35, "angle_step": 0.6,
                "refine_t_start": 0.05, "refine_step": 0.1, "resample": 100, "guided": 0.3, "place": 0.25,
                "carry": 0.5, "group": 0.2, "focus": 0.5, "tries": 3, "polish_every": 100,
                "finish_every": 200, "finish_growth": 1.0, "finish_tries": 3, "finish_left": 2}

    def minimize(self, problem, stage, *, iterations, rng, x0=None, lambda_start=1.0, callback=None):
        rng = normalise_rng(rng)
        o = self.options
        chains = int(o["chains"])
        if iterations < 1:
            raise SolverError(f"iterations must be at least 1, not {iterations}")
        X = problem.random_params(rng, chains, stage) if x0 is None else np.array(
            np.broadcast_to(x0, (chains, problem.dim)) if np.ndim(x0) == 1 else x0[np.arange(chains) % len(x0)])
        X = np.array(X, dtype=float)  # a private, writable copy
        # a fine stage that starts from a coarse result refines it: cooler, with shorter steps
        refine = stage != STAGE_2D and x0 is not None
        t_start = o["refine_t_start"] if refine else o["t_start"]
        moves = _Moves(problem, stage, o["refine_step"] if refine else o["step"], o["angle_step"], o["guided"],
                       o["place"], o["carry"], o["group"])
        phases = max(int(o["phases"]), 1) if lambda_start > 1 else 1
        lams = [lambda_start - (lambda_start - 1.0) * p / max(phases - 1, 1) for p in range(phases)]
        if phases == 1:
            lams = [1.0] if lambda_start <= 1 else [lambda_start]
        decay = (o["t_end"] / t_start) ** (1.0 / max(iterations - 1, 1))
        phase = 0
        lam = lams[0]
        tries = max(int(o["tries"]), 1)
        W = np.empty((chains * (1 + tries), problem.n_frames, problem.n_instances, 5))
        S = W[:chains]  # the chains' decoded states, a view: candidates follow them in W
        S[:] = problem.decode(X)
        # the candidates' rows are the chains' own but where the last move changed them: only those are copied
        # back after each iteration (a whole copy of every state costs as much as a large snippet is big)
        C_rows = W[chains:].reshape(chains * tries, -1, 5)  # (chains * tries, F * N, 5) views
        S_rows = S.reshape(chains, -1, 5)

        def resync(rows=None):  # the candidates' rows from the chains' states again
            if rows is None:
                W[chains:].reshape(chains, tries, *S.shape[1:])[:] = S[:, None]
            else:
                C_rows[:, rows] = np.repeat(S_rows[:, rows], tries, axis=0)
        resync()
        # every term of every chain's cost (constraint costs, penetration depths), kept up to date move by
        # move: a move's old terms are read here, only its candidates are evaluated
        _, _, weights, tolerance = problem.term_layout(stage)
        T = problem.term_costs(S, lam, stage, weighted=False)
        C = T @ weights
        nfev = chains
        movable = moves.movable
        incidence = problem.incidence(stage)[:, movable] if len(movable) else None  # sparse: (terms, movable)
        focus = float(o["focus"])

        def refocus():  # selection weights: uniform, plus the cost of the terms each variable can change
            heat = incidence.T @ (T.mean(axis=0) * weights)
            total = heat.sum()
            share = np.full(len(movable), 1.0 / len(movable))
            if total > 0 and focus > 0:
                share = (1.0 - focus) * share + focus * heat / total
            return np.cumsum(share)

        best_x, best_c, best_t = None, math.inf, None
        if lams[-1] == 1.0 and phases == 1:
            j = int(np.argmin(C))
            best_x, best_c, best_t = X[j].copy(), float(C[j]), T[j].copy()
        checked = math.inf  # the best cost at the last convergence check
        polish_every, polished = int(o["polish_every"]), 0
        finish_at, finish_unmet, finished = int(o["finish_every"]), len(tolerance) + 1, False
        finish_at_least = finish_at
        # the tries, in the order they are due: worked out beside the annealing where a second core is free
        rule = _Tries(problem, stage, tolerance, int(o["finish_tries"]), int(o["finish_left"]),
                       bool(finish_at) and stage != STAGE_2D and len(problem.variables) >= _beside.BESIDE_FROM
                       and second_core())
        met = None  # the try that met every term
        history = np.empty(iterations)
        stop = "budget"
        metropolis = Metropolis(t_start)  # Eq. 8-9 at the current temperature
        nit = 0
        cumulative = None
        for i in range(iterations):
            if not len(movable):
                break
            p = min(i * phases // iterations, phases - 1)
            if p != phase:  # a tighter landscape: re-evaluate the current states under the new λ
                phase, lam = p, lams[p]
                T = problem.term_costs(S, lam, stage, weighted=False)
                C = T @ weights
                nfev += chains
                if phase == phases - 1:
                    j = int(np.argmin(C))
                    best_x, best_c, best_t = X[j].copy(), float(C[j]), T[j].copy()
            if cumulative is None:
                cumulative = refocus()
            vi = int(movable[min(int(np.searchsorted(cumulative, rng.random() * cumulative[-1], side="right")),
                                 len(movable) - 1)])
            move = moves.pick(rng, vi)
            kind = moves.terms(*move)
            # `tries` candidates per chain after the current states in W: only the rows the move changes
            # are decoded again, only the terms it can change are evaluated
            proposal = moves.propose(np.repeat(X, tries, axis=0) if tries > 1 else X, rng, lam, W[chains:], vi, move)
            problem.decode_move(proposal, W[chains:], vi, kind)
            local = problem.local(vi, kind)
            places = local.places(stage)
            new_terms = problem.local_term_costs(W[chains:], vi, lam, stage, kind)
            C_new = np.repeat(C - T[:, places] @ weights[places], tries) + new_terms @ weights[places]
            nfev += chains * tries
            if tries > 1:  # one candidate per chain, drawn by its Boltzmann weight (Eq. 8)
                pick = np.arange(chains) * tries + metropolis.choose(C_new.reshape(chains, tries), rng)
                proposal, new_terms, C_new = proposal[pick], new_terms[pick], C_new[pick]
            else:
                pick = np.arange(chains)
            accept = metropolis.accept(C, C_new, rng)  # Eq. 9
            if accept.any():
                X[accept] = proposal[accept]
                moved = np.flatnonzero(accept)
                S_rows[np.ix_(moved, local.rows)] = C_rows[np.ix_(pick[moved], local.rows)]
                T[np.ix_(accept, places)] = new_terms[accept]
                C[accept] = C_new[accept]
                if phase == phases - 1:
                    j = int(np.argmin(C))
                    if C[j] < best_c:
                        best_x, best_c, best_t = X[j].copy(), float(C[j]), T[j].copy()
            resync(local.rows)
            if o["resample"] and (i + 1) % o["resample"] == 0:
                if chains > 1:  # selection: the worse half of the chains continue from copies of the better half
                    order = np.argsort(C, kind="stable")
                    half = chains // 2
                    worse, better = order[chains - half:], order[:half]
                    X[worse], S[worse], T[worse] = X[better], S[better], T[better]
                    resync()
                C = T @ weights  # exact sums again, rather than sums of differences
                cumulative = refocus()
            shown = best_c if best_c < math.inf else float(C.min())  # before the final phase: the current best
            history[i] = shown
            nit = i + 1
            metropolis.cool(decay)
            if callback is not None and callback(Progress(stage, nit, iterations, shown, metropolis.t, lam)):
                stop = "callback"
                break
            # the best state is only kept in the final phase, where λ = 1: its terms say what is unmet
            if best_x is not None and (best_c <= 0.0 or nit % 25 == 0 and best_c < checked):
                checked = best_c
                violated = best_t > tolerance
                if best_c <= 0.0 or not violated.any():
                    stop = "converged"  # every constraint within tolerance and nothing colliding
                    break
                if polish_every and stage != STAGE_2D and nit - polished >= polish_every:
                    # a nearly met state often needs only small turns and shifts of the variables of its
                    # unmet terms: polish those, and let the worst chain continue from the result
                    polished = nit
                    touched = movable[incidence.T @ violated.astype(float) > 0]
                    x = problem.polish(best_x, 1, touched)
                    terms = problem.term_costs(problem.decode(x[None]), 1.0, stage, weighted=False)[0]
                    nfev += problem.polish_evaluations(1, touched) + 1
                    if terms @ weights < best_c:
                        w = int(np.argmax(C))
                        X[w], S[w], T[w] = x, problem.decode(x[None])[0], terms
                        resync()
                        C[w] = terms @ weights
                        best_x, best_c, best_t = x.copy(), float(C[w]), terms.copy()
                        history[i] = best_c
                        if not (terms > tolerance).any():
                            stop = "converged"
                            break
            if (finish_at and stage != STAGE_2D and best_x is not None and nit >= finish_at and nit < iterations
                    and not rule.capped):
                unmet = int((best_t > tolerance).sum())
                if unmet < finish_unmet:  # fewer unmet terms than at the last try: polish it all (budget rule)
                    finish_unmet = unmet
                    finish_at = max(nit + finish_at_least, int(o["finish_growth"] * nit))
                    rule.due(best_x, nit, X, nfev, rng)
            if rule.waiting and (met := rule.settle()) is not None:
                break
        if met is None and rule.waiting:  # tries still under way or due when the loop ended, settled in order
            met = rule.settle(wait=True)
        rule.close()
        if met is not None:  # a try met every term: the stage ends as it was when that try was due
            best_x, best_t, finished, stop = met.x, met.terms, True, "met"
            nit, X, nfev = met.nit, met.chains, met.nfev
            rng.bit_generator.state = met.generator
        nfev += rule.evaluations  # the settled tries' (to the one that met)
        if best_x is not None:  # the incremental sums drift by rounding: report the exact cost
            best_c = float(problem.cost(best_x[None], 1.0 if lams[-1] == 1.0 else lams[-1], stage)[0])
        if best_x is None or lams[-1] != 1.0:  # stopped before the final phase, or a relaxed run: judge at λ = 1
            C1 = problem.cost(X, 1.0, stage)
            nfev += chains
            j = int(np.argmin(C1))
            best_x, best_c = X[j].copy(), float(C1[j])
        return StageResult(best_x, best_c, nit, nfev, history[:nit], stop, X.copy(), self.name, stage,
                           {"chains": chains, "phases": phases, "lambdas": lams, "finished": finished,
                            "tries": rule.settled}).finish(problem)


@dataclass
class _Try:
    """One try of the budget rule: the best state when it was due, and the stage as it was then (its iterations,
    its chains' states, its evaluations but the tries', its generator's state); once settled, the polished state
    and its terms."""

    start: np.ndarray
    nit: int
    chains: np.ndarray
    nfev: int
    generator: dict
    x: np.ndarray | None = None
    terms: np.ndarray | None = None


class _Tries:
    """The budget rule's tries of one annealing stage, settled in the order they were due.

    A failed try changes nothing of the search, so where each try is due does not depend on how the ones before it
    came out: only whether there are any more does (the first that meets every term ends the stage where it was due;
    the cap ends the tries). So with ``beside``, each try is worked out in a second process (:mod:`solver.beside`),
    one at a time, while the annealing goes on; a try due while another is under way waits its turn, from the best
    state it was due with. Tries due after the cap are dropped, and the stage that one met ends as it was when that
    try was due: the result is the same as working every try out at once where it is due (without ``beside``)."""

    def __init__(self, problem: Problem, stage: str, tolerance: np.ndarray, most: int, left_most: int, beside: bool):
        self.problem, self.stage, self.tolerance = problem, stage, tolerance
        self.most, self.left_most, self.beside = most, left_most, beside
        self.queue: list[_Try] = []  # due, not begun
        self.running: tuple[Beside, _Try] | None = None
        self.tried = 0  # failed tries settled
        self.settled = 0  # tries settled, failed or not
        self.capped = False
        self.evaluations = 0  # the states the settled tries evaluated
        self._per_try = None

    @property
    def waiting(self) -> bool:
        return self.running is not None or bool(self.queue)

    def due(self, best_x: np.ndarray, nit: int, chains: np.ndarray, nfev: int, rng: np.random.Generator) -> None:
        self.queue.append(_Try(best_x.copy(), nit, chains.copy(), nfev, rng.bit_generator.state))

    def settle(self, wait: bool = False) -> _Try | None:
        """Settle, in order, the tries that are done (with ``wait``, all of them) and begin the next: the first
        that met every term, or None."""
        while True:
            if self.running is None:
                if not self.queue or self.capped:
                    self.queue.clear()
                    return None
                due = self.queue.pop(0)
                # a try begun while the stage waits for it is worked out here: a process would only be waited for
                work = partial(_finished, self.problem, due.start, self.stage)
                self.running = (Beside(work, self.beside and not wait), due)
            job, due = self.running
            if self.beside and not wait and not job.ready():
                return None
            due.x, due.terms = job.result()
            self.running = None
            self.settled += 1
            if self._per_try is None:
                self._per_try = 2 * self.problem.polish_evaluations() + 1
            self.evaluations += self._per_try
            left = int((due.terms > self.tolerance).sum())
            if not left:
                self.queue.clear()
                return due
            self.tried += 1
            if self.tried >= self.most or left > self.left_most:
                self.capped = True  # the cap: no more tries in this stage (a failed one changed nothing)

    def close(self) -> None:
        if self.running is not None:
            self.running[0].close()
            self.running = None
        self.queue.clear()


def _finished(problem: Problem, x: np.ndarray, stage: str) -> tuple[np.ndarray, np.ndarray]:
    """A try of the budget rule: ``x`` with the pipeline's whole polish, and the polished state's terms."""
    x = problem.finish(x)
    return x, problem.term_costs(problem.decode(x[None]), 1.0, stage, weighted=False)[0]


class _Objective:
    """The stage's cost as scipy sees it: a function of the active dimensions only, one state per call,
    its gradient from one batched finite-difference evaluation, the best state seen, progress polls."""

    def __init__(self, problem: Problem, stage: str, base: np.ndarray, iterations: int, callback):
        self.problem, self.stage, self.iterations, self.callback = problem, stage, iterations, callback
        self.active = _active_dims(problem, stage)
        self.base = base
        self.counter = {"nfev": 0}
        self.best_c, self.best_x = math.inf, base.copy()
        self.history: list[float] = []

    @property
    def bounds(self):
        return list(zip(self.problem.lower[self.active], self.problem.upper[self.active], strict=True))

    def full(self, z: np.ndarray) -> np.ndarray:
        x = self.base.copy()
        x[self.active] = z
        return x

    def batch(self, Z: np.ndarray) -> np.ndarray:
        X = np.repeat(self.base[None], len(Z), axis=0)
        X[:, self.active] = Z
        self.counter["nfev"] += len(Z)
        return self.problem.cost(self.problem.clip(X), 1.0, self.stage)

    def __call__(self, z: np.ndarray) -> float:
        c = float(self.batch(z[None])[0])
        if c < self.best_c:
            self.best_c, self.best_x = c, self.full(z)
        _poll(self.callback, self.counter, self.progress())
        return c

    def gradient(self, z: np.ndarray, eps: float = 1e-5) -> np.ndarray:
        Z = np.repeat(z[None], len(z) + 1, axis=0)
        Z[1:] += np.eye(len(z)) * eps
        c = self.batch(Z)
        return (c[1:] - c[0]) / eps

    def progress(self) -> Progress:
        return Progress(self.stage, len(self.history), self.iterations, self.best_c)

    def record(self) -> bool:
        """At each of scipy's own iterations: note the best cost; True asks scipy to stop."""
        self.history.append(self.best_c)
        if self.callback is not None and self.callback(self.progress()):
            raise _Stopped
        return self.best_c <= 0.0

    def result(self, backend: str, nit: int | None, stopped: bool) -> StageResult:
        stop = "callback" if stopped else "converged" if self.best_c <= 0.0 else "budget"
        x = self.problem.clip(self.best_x[None])[0]
        history = np.array(self.history if self.history else [self.best_c])
        return StageResult(x, self.best_c, len(self.history) if nit is None else nit, self.counter["nfev"],
                           history, stop, x[None].copy(), backend, self.stage).finish(self.problem)


def _start(problem: Problem, stage: str, rng, x0) -> np.ndarray:
    return problem.random_params(rng, 1, stage)[0] if x0 is None else np.array(np.atleast_2d(x0)[0], dtype=float)


@register
class BasinHopping(Backend):
    """``scipy.optimize.basinhopping`` over the same cost: random hops (the same moves as ``anneal``)
    followed by L-BFGS-B with gradients from one batched finite-difference evaluation.
    ``iterations`` is the number of hops."""

    name = "basinhopping"
    defaults = {"T": 0.3, "local_iterations": 30, "step": 0.35, "angle_step": 0.6}

    def minimize(self, problem, stage, *, iterations, rng, x0=None, lambda_start=1.0, callback=None):
        from scipy.optimize import basinhopping

        rng = normalise_rng(rng)
        o = self.options
        objective = _Objective(problem, stage, _start(problem, stage, rng, x0), iterations, callback)
        moves = _Moves(problem, stage, o["step"], o["angle_step"])

        class Step:
            stepsize = 1.0

            def __call__(self, z):
                return moves.propose(objective.full(z)[None], rng, self.stepsize)[0][objective.active]

        stopped = False
        try:
            basinhopping(objective, objective.base[objective.active], niter=iterations, T=o["T"], take_step=Step(),
                         seed=rng, callback=lambda z, f, accepted: objective.record(),
                         minimizer_kwargs={"method": "L-BFGS-B", "jac": objective.gradient, "bounds": objective.bounds,
                                           "options": {"maxiter": int(o["local_iterations"])}})
        except _Stopped:
            stopped = True
        return objective.result(self.name, None, stopped)


@register
class DualAnnealing(Backend):
    """``scipy.optimize.dual_annealing`` over the same cost; ``iterations`` is its ``maxiter``. Its local
    searches get the same batched finite-difference gradient."""

    name = "dual_annealing"
    defaults = {"no_local_search": False, "maxfun": None}

    def minimize(self, problem, stage, *, iterations, rng, x0=None, lambda_start=1.0, callback=None):
        from scipy.optimize import dual_annealing

        rng = normalise_rng(rng)
        objective = _Objective(problem, stage, _start(problem, stage, rng, x0), iterations, callback)
        active = objective.active
        kwargs = {"maxiter": iterations, "seed": rng,
                  "x0": np.clip(objective.base[active], problem.lower[active], problem.upper[active]),
                  "callback": lambda z, f, context: objective.record(),
                  "no_local_search": bool(self.options["no_local_search"]),
                  "minimizer_kwargs": {"method": "L-BFGS-B", "jac": objective.gradient, "bounds": objective.bounds}}
        if self.options["maxfun"]:
            kwargs["maxfun"] = int(self.options["maxfun"])
        nit, stopped = None, False
        try:
            # scipy calls back at new minima only: the history is the best cost at each of them
            nit = dual_annealing(objective, objective.bounds, **kwargs).nit
        except _Stopped:
            stopped = True
        return objective.result(self.name, nit, stopped)
