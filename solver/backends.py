"""Minimisation backends behind one interface, registered by name.

A backend sees a :class:`~solver.problem.Problem` and a stage, never the spec or the graph. Every
backend takes one ``rng`` (a seed or a ``numpy.random.Generator``), one budget in iterations (never
wall time, so results do not depend on the machine), an optional start population and one callback
signature, and returns a :class:`StageResult`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from constraints.state import YAW as YAW_COL
from constraints.state import X as X_COL
from constraints.state import Y as Y_COL
from solver.errors import SolverError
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
        return self.stop_reason in ("budget", "converged", "callback")

    @property
    def message(self) -> str:
        return {"budget": "iteration budget spent", "converged": "every constraint met, nothing colliding",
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


class _Moves:
    """Vectorised proposals: one move per chain, on one randomly picked variable (section 6.2).

    Besides the paper's random moves (p -> p + λδp; θ -> θ + δθ), a share ``guided`` of the moves is
    data-driven: a position jumps next to one of the variable's constraint partners, or a body (or
    head) turns to face one. These proposals shorten the search; acceptance stays Metropolis-Hastings.
    """

    ROLES = ("x", "y", "yaw", "head", "sx", "sy", "surface")

    def __init__(self, problem: Problem, stage: str, step: float, angle_step: float, guided: float = 0.3):
        self.problem, self.stage = problem, stage
        self.step, self.angle_step, self.guided = step, angle_step, guided
        self.movable = problem.movable(stage)
        table = -np.ones((len(problem.variables), len(self.ROLES)), dtype=np.intp)
        for vi, var in enumerate(problem.variables):
            for r, role in enumerate(self.ROLES):
                table[vi, r] = var.params.get(role, -1)
        self.table = table
        self.n_candidates = np.array([max(len(v.candidates), 1) for v in problem.variables])
        self.furniture = np.array([problem.compiled.categories[v.instance].kind == "furniture" and "yaw" in v.params
                                   for v in problem.variables], dtype=bool)
        # partners: for each variable, (frame, own instance, partner instance, reach) of its constraints
        partners = problem.partners()
        self.partner_count = np.array([len(partners[v]) for v in range(len(problem.variables))])
        width = max(self.partner_count.max(initial=0), 1)
        self.partner = np.zeros((len(problem.variables), width, 4))
        for vi, rows in enumerate(partners):
            for m, row in enumerate(rows):
                self.partner[vi, m] = row

    def propose(self, X: np.ndarray, rng: np.random.Generator, lam: float, var: np.ndarray | None = None,
                state: np.ndarray | None = None) -> np.ndarray:
        """One move per row of ``X``; ``var`` picks the variable of each row (random when omitted);
        ``state`` is ``X`` decoded, when the caller has it."""
        B = X.shape[0]
        new = X.copy()
        if len(self.movable) == 0:
            return new
        if var is None:
            var = self.movable[rng.integers(len(self.movable), size=B)]
        idx = self.table[var]  # (B, roles)
        rows = np.arange(B)
        ix, iy, iyaw, ihead, isx, isy, isurf = idx.T
        has_pos = (ix >= 0) | (isx >= 0)
        if self.stage == STAGE_2D:
            # positions only, but a furniture's yaw turns its boundary, sides and tops, on which position
            # constraints are measured: it may turn in 2D too
            move_rot = self.furniture[var] & (rng.random(B) < 0.3)
            move_pos = has_pos & ~move_rot
        else:
            # fine stage: position 0.2 / rotation 0.8; a character's rotation is body 0.7 / head 0.3
            u = rng.random(B)
            move_pos = has_pos & (u < 0.2)
            move_rot = ~move_pos
        step = self.step * lam
        noise = rng.normal(0.0, step, size=(B, 2))
        for column, target in ((0, ix), (1, iy)):
            m = move_pos & (target >= 0)
            new[rows[m], target[m]] += noise[m, column]
        # items on surfaces: local coordinates in [-1, 1]; sometimes jump to another surface
        jump = move_pos & (isurf >= 0) & (rng.random(B) < 0.25)
        for column, target in ((0, isx), (1, isy)):
            m = move_pos & (target >= 0)
            new[rows[m], target[m]] += noise[m, column] * 2.0
            new[rows[jump], target[jump]] = rng.uniform(-1, 1, size=jump.sum())
        new[rows[jump], isurf[jump]] = rng.integers(0, self.n_candidates[var[jump]]) + 0.5
        head = move_rot & (ihead >= 0) & (rng.random(B) < 0.3)
        body = move_rot & ~head & (iyaw >= 0)
        if move_rot.any():
            angle = rng.normal(0.0, self.angle_step * lam, size=B)
            wild = rng.random(B) < 0.1  # now and then a fresh direction, to leave a wrong basin
            angle[wild] = rng.uniform(-np.pi, np.pi, size=wild.sum())
            new[rows[body], iyaw[body]] += angle[body]
            new[rows[head], ihead[head]] += angle[head] * 0.5
        guided = (rng.random(B) < self.guided) & (self.partner_count[var] > 0)
        if guided.any():
            self._guide(X if state is None else None, state, new, rng, var, idx, guided & move_pos & has_pos,
                        guided & body, guided & head)
        return self.problem.clip(new)

    def _guide(self, X, state, new, rng, var, idx, position, body, head):
        """Data-driven moves toward (or facing) a random constraint partner in the current state."""
        if state is None:
            state = self.problem.decode(X)
        B = len(var)
        pick = (rng.random(B) * self.partner_count[var]).astype(np.intp)
        frame, own, other, reach = self.partner[var, pick].T
        frame, own, other = frame.astype(np.intp), own.astype(np.intp), other.astype(np.intp)
        rows = np.arange(B)
        target = state[rows, frame, other]
        me = state[rows, frame, own]
        ix, iy, iyaw, ihead, isx, isy = idx[:, 0], idx[:, 1], idx[:, 2], idx[:, 3], idx[:, 4], idx[:, 5]
        if position.any():
            direction = rng.uniform(-np.pi, np.pi, size=B)
            radius = reach * rng.uniform(0.5, 1.0, size=B)
            wanted_x = target[:, X_COL] + radius * np.cos(direction)
            wanted_y = target[:, Y_COL] + radius * np.sin(direction)
            m = position & (ix >= 0)
            new[rows[m], ix[m]] = wanted_x[m]
            new[rows[m], iy[m]] = wanted_y[m]
            # half of these jumps also turn to face the partner from the new place: a position and an
            # orientation that only pay off together (a mirror moved in front of its chair)
            turn = m & (iyaw >= 0) & (rng.random(B) < 0.5)
            facing = np.arctan2(target[:, Y_COL] - wanted_y, target[:, X_COL] - wanted_x)
            new[rows[turn], iyaw[turn]] = facing[turn]
            m = position & (isx >= 0)
            if m.any():  # an item on a surface: the surface point under the wanted position
                sx, sy = self.problem.surface_coordinates(new[m], var[m], wanted_x[m], wanted_y[m], frame[m],
                                                          state[m])
                new[rows[m], isx[m]] = sx
                new[rows[m], isy[m]] = sy
        facing = np.arctan2(target[:, Y_COL] - me[:, Y_COL], target[:, X_COL] - me[:, X_COL])
        facing += rng.normal(0.0, 0.1, size=B)
        # parameters may be relative to a parent's yaw: turn by the difference to the wanted world yaw
        turn = facing - me[:, YAW_COL]
        new[rows[body], iyaw[body]] = new[rows[body], iyaw[body]] + turn[body]
        new[rows[head], ihead[head]] = facing[head] - me[head, YAW_COL]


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

    Each iteration moves one variable, the same in every chain (a random one each time), so only the
    constraint instances and collider pairs that variable touches are evaluated: C' = C - local(X) +
    local(X'). Over an iteration budget this is the paper's one-instance-per-proposal scheme.
    """

    name = "anneal"
    defaults = {"chains": 16, "t_start": 0.5, "t_end": 1e-3, "phases": 3, "step": 0.35, "angle_step": 0.6,
                "refine_t_start": 0.05, "refine_step": 0.1, "resample": 100, "guided": 0.3}

    def minimize(self, problem, stage, *, iterations, rng, x0=None, lambda_start=1.0, callback=None):
        rng = normalise_rng(rng)
        o = self.options
        chains = int(o["chains"])
        if iterations < 1:
            raise SolverError(f"iterations must be at least 1, not {iterations}")
        X = problem.random_params(rng, chains, stage) if x0 is None else np.array(
            np.broadcast_to(x0, (chains, problem.dim)) if np.ndim(x0) == 1 else x0[np.arange(chains) % len(x0)])
        if stage == STAGE_2D:  # orientation plays no part in 2D
            X = X.copy()
        # a fine stage that starts from a coarse result refines it: cooler, with shorter steps
        refine = stage != STAGE_2D and x0 is not None
        t_start = o["refine_t_start"] if refine else o["t_start"]
        moves = _Moves(problem, stage, o["refine_step"] if refine else o["step"], o["angle_step"], o["guided"])
        phases = max(int(o["phases"]), 1) if lambda_start > 1 else 1
        lams = [lambda_start - (lambda_start - 1.0) * p / max(phases - 1, 1) for p in range(phases)]
        if phases == 1:
            lams = [1.0] if lambda_start <= 1 else [lambda_start]
        decay = (o["t_end"] / t_start) ** (1.0 / max(iterations - 1, 1))
        phase = 0
        lam = lams[0]
        C = problem.cost(X, lam, stage)
        S = problem.decode(X)
        nfev = chains
        best_x, best_c = None, math.inf
        if lams[-1] == 1.0 and phases == 1:
            j = int(np.argmin(C))
            best_x, best_c = X[j].copy(), float(C[j])
        history = np.empty(iterations)
        stop = "budget"
        t = t_start
        nit = 0
        for i in range(iterations):
            p = min(i * phases // iterations, phases - 1)
            if p != phase:  # a tighter landscape: re-evaluate the current states under the new λ
                phase, lam = p, lams[p]
                C = problem.cost(X, lam, stage)
                nfev += chains
                if phase == phases - 1:
                    j = int(np.argmin(C))
                    best_x, best_c = X[j].copy(), float(C[j])
            # one variable per iteration, the same in every chain, so that only the constraints and
            # collider pairs it touches are evaluated: C' = C - local(X) + local(X')
            vi = int(moves.movable[rng.integers(len(moves.movable))]) if len(moves.movable) else -1
            if vi < 0:
                break
            proposal = moves.propose(X, rng, lam, np.full(chains, vi), state=S)
            S_new = problem.decode(proposal)
            local = problem.local_cost(np.concatenate([S, S_new]), vi, lam, stage)
            C_new = C + local[chains:] - local[:chains]
            nfev += chains
            # Eq. 9: accept with probability min(exp((C - C') / t), 1)
            accept = rng.random(chains) < np.exp(np.minimum((C - C_new) / t, 0.0))
            X[accept] = proposal[accept]
            S[accept] = S_new[accept]
            C[accept] = C_new[accept]
            if phase == phases - 1:
                j = int(np.argmin(C))
                if C[j] < best_c:
                    best_x, best_c = X[j].copy(), float(C[j])
            if o["resample"] and nit and nit % o["resample"] == 0 and chains > 1:
                # selection: the worse half of the chains continue from copies of the better half
                order = np.argsort(C, kind="stable")
                half = chains // 2
                worse, better = order[chains - half:], order[:half]
                X[worse], S[worse], C[worse] = X[better], S[better], C[better]
            shown = best_c if best_c < math.inf else float(C.min())  # before the final phase: the current best
            history[i] = shown
            nit = i + 1
            t *= decay
            if callback is not None and callback(Progress(stage, nit, iterations, shown, t, lam)):
                stop = "callback"
                break
            if best_x is not None and (best_c <= 0.0 or nit % 25 == 0 and problem.met(best_x[None], stage)[0]):
                stop = "converged"  # every constraint within tolerance and nothing colliding
                break
        if best_x is not None:  # the incremental sums drift by rounding: report the exact cost
            best_c = float(problem.cost(best_x[None], 1.0 if lams[-1] == 1.0 else lams[-1], stage)[0])
        if best_x is None or lams[-1] != 1.0:  # stopped before the final phase, or a relaxed run: judge at λ = 1
            C1 = problem.cost(X, 1.0, stage)
            nfev += chains
            j = int(np.argmin(C1))
            best_x, best_c = X[j].copy(), float(C1[j])
        return StageResult(best_x, best_c, nit, nfev, history[:nit], stop, X.copy(), self.name, stage,
                           {"chains": chains, "phases": phases, "lambdas": lams}).finish(problem)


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
