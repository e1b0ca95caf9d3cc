"""The instantiation problem (section 6.2): variables, their decoding into poses, a batched cost.

Backends see only this object: a flat parameter vector per state, its bounds, a batched cost
``cost(X, lam)`` and a move proposal ``propose(X, rng, lam)``. They never see the spec or the graph.

Variables. An instance gets one pose variable per *run*: consecutive keyframes in which its
interactions (edges in and out, and its attachment) stay the same, so one move moves it in all of
them (cross-frame links, section 6.2.1); furniture keeps one variable for the whole snippet. An
attached child (a sitter on a chair, an item in a hand) has no position of its own: it is placed at
its parent's anchor; in the fine stage it keeps its own orientation (section 6.1.3), kept relative to
the parent's so that turning a chair turns its sitter. A child ``above``
a furniture slides on the parent's top surface in the parent's frame; a movable item attached to
nobody is bound to one of the furniture top surfaces the spec allows and may jump between them. One
centre furniture is fixed at the origin. Positions stay inside the room.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from constraints.compiler import CompiledConstraints, ConstraintGroup, StateBatch
from constraints.state import HEAD, YAW, X, Y, Z
from dsl import ast
from solver.colliders import BandPairs, CirclePairs, band_rows

COLLISION_WEIGHT = 10.0  # cost per metre of penetration: one 10 cm overlap weighs one unmet constraint
HEAD_LIMIT = np.pi / 2  # a head turns at most 90 degrees from the body
STAGE_2D, STAGE_3D = "2d", "3d"
# what "satisfied" means: a position within 1 cm of its target distance (Eq. 6 cost <= 0.01), an
# orientation within 15 degrees (Eq. 7 cost <= (1 - cos 15°) / 2); a collision is 1 cm of overlap
TOLERANCE = {"position": 0.01, "orientation": float((1 - np.cos(np.radians(15))) / 2)}
COLLISION_TOLERANCE = 0.01


@dataclass
class Variable:
    """One pose variable: an instance over a run of keyframes."""

    instance: int
    frames: list[int]
    kind: str  # "free" | "attached" | "surface" | "fixed"
    character: bool
    params: dict[str, int] = field(default_factory=dict)  # role -> index in the parameter vector
    candidates: list[tuple[int, int]] = field(default_factory=list)  # surface: (parent instance, surface row)


@dataclass
class Dim:
    lo: float
    hi: float
    role: str  # x, y, yaw, head, sx, sy, surface
    variable: int


class Problem:
    """The cost landscape of one snippet's instantiation."""

    def __init__(self, compiled: CompiledConstraints, *, collision_weight: float = COLLISION_WEIGHT):
        self.compiled = compiled
        self.collision_weight = collision_weight
        spec = compiled.spec
        self.n_frames = F = compiled.n_frames
        self.n_instances = N = len(compiled.instances)
        self.room = (spec.room_size[0] / 2, spec.room_size[1] / 2)
        cats = compiled.categories
        present = compiled.present
        attach = {(a.frame, a.child): a for a in compiled.attachments}
        self._attach = attach
        index = {node_id: i for i, node_id in enumerate(compiled.instances)}
        self.index = index

        # the centre furniture: the first instance of the spec's centre category (else of any furniture)
        centre = None
        for i, c in enumerate(cats):
            if c.kind == "furniture" and (spec.center is None or c.name == spec.center):
                centre = i
                break
        self.centre = centre

        # top surfaces of furniture instances: rows (instance, centre x, centre y, half x, half y, height)
        surfaces: list[tuple] = []
        surface_rows: dict[int, list[int]] = {}
        for i, c in enumerate(cats):
            for top in c.tops.values():
                surface_rows.setdefault(i, []).append(len(surfaces))
                fp = top.footprint
                if fp.shape == "circle":
                    h = fp.radius / np.sqrt(2)
                    surfaces.append((i, fp.offset[0], fp.offset[1], h, h, top.height))
                else:
                    poly = np.asarray(fp.polygon())
                    lo, hi = poly.min(0), poly.max(0)
                    surfaces.append((i, *((lo + hi) / 2), *((hi - lo) / 2), top.height))
        self.surfaces = np.asarray(surfaces, dtype=float).reshape(-1, 6)

        interactions = [[set() for _ in range(N)] for _ in range(F)]
        for k, frame in enumerate(compiled.keyframes):
            for u, v, category in frame.interactions():
                interactions[k][index[u]].add(("out", category, v))
                interactions[k][index[v]].add(("in", category, u))

        def classify(k: int, i: int):
            a = attach.get((k, compiled.instances[i]))
            if i == centre:
                return ("fixed",)
            if a is not None:
                parent = index[a.parent]
                if a.free:
                    rows = [r for r in surface_rows.get(parent, [])]
                    return ("surface", tuple((parent, r) for r in rows))
                return ("attached", parent, a.anchor)
            if cats[i].kind == "item":
                allowed = set(spec.surfaces_for(cats[i]))
                rows = tuple((j, r) for j in range(N) if present[k, j] and cats[j].name in allowed
                             for r in surface_rows.get(j, []))
                if rows:
                    return ("surface", rows)
            return ("free",)

        variables: list[Variable] = []
        self.var_of = -np.ones((F, N), dtype=int)
        for i in range(N):
            previous_key = None
            for k in range(F):
                if not present[k, i]:
                    previous_key = None
                    continue
                klass = classify(k, i)
                key = klass if cats[i].kind == "furniture" else (klass, frozenset(interactions[k][i]))
                if key != previous_key:
                    kind = klass[0]
                    var = Variable(i, [], kind, cats[i].is_character)
                    if kind == "surface":
                        var.candidates = list(klass[1])
                    variables.append(var)
                    previous_key = key
                variables[-1].frames.append(k)
                self.var_of[k, i] = len(variables) - 1
        self.variables = variables

        # parameter layout
        dims: list[Dim] = []
        hx, hy = self.room

        def add(var_index: int, role: str, lo: float, hi: float):
            variables[var_index].params[role] = len(dims)
            dims.append(Dim(lo, hi, role, var_index))

        for vi, var in enumerate(variables):
            if var.kind == "free":
                radius = cats[var.instance].radius
                add(vi, "x", -hx + radius, hx - radius)
                add(vi, "y", -hy + radius, hy - radius)
            if var.kind == "surface":
                if len(var.candidates) > 1:
                    add(vi, "surface", 0.0, len(var.candidates) - 1e-9)
                add(vi, "sx", -1.0, 1.0)
                add(vi, "sy", -1.0, 1.0)
            if var.kind != "fixed":
                add(vi, "yaw", -np.pi, np.pi)
                if var.character:
                    add(vi, "head", -HEAD_LIMIT, HEAD_LIMIT)
        self.dims = dims
        self.lower = np.array([d.lo for d in dims])
        self.upper = np.array([d.hi for d in dims])
        self.circular = np.array([d.role == "yaw" for d in dims], dtype=bool)
        self._build_decoder()
        self._build_colliders()
        self._build_groups()

    # -- decoding ------------------------------------------------------------------------------------------

    @property
    def dim(self) -> int:
        return len(self.dims)

    def _build_decoder(self):
        cats = self.compiled.categories
        direct: dict[int, list[tuple[int, int, int]]] = {X: [], Y: [], YAW: [], HEAD: []}
        for var in self.variables:
            for role, column in (("x", X), ("y", Y), ("yaw", YAW), ("head", HEAD)):
                if role in var.params:
                    direct[column].extend((k, var.instance, var.params[role]) for k in var.frames)
        self._direct = {c: tuple(np.array(a, dtype=np.intp).reshape(-1, 3).T) for c, a in direct.items()}

        # derived placements, in dependency levels (parents before children)
        depth = np.zeros((self.n_frames, self.n_instances), dtype=int)
        for k in range(self.n_frames):
            for i in range(self.n_instances):
                depth[k, i] = self._depth(k, i, set())
        rigid_levels: dict[int, list] = {}
        surface_levels: dict[int, list] = {}
        for var in self.variables:
            for k in var.frames:
                level = depth[k, var.instance]
                if var.kind == "attached":
                    a = self._attach[(k, self.compiled.instances[var.instance])]
                    parent = self.index[a.parent]
                    anchor = {"seat": cats[parent].seat, "hand": cats[parent].hand}.get(a.anchor)
                    if a.anchor == "top":
                        row = self.surfaces[[r for r in range(len(self.surfaces)) if self.surfaces[r, 0] == parent][0]]
                        offset, height = (row[1], row[2]), row[5]
                    elif anchor is None:
                        offset, height = (0.0, 0.0), 0.0
                    else:
                        offset, height = anchor.offset, anchor.height
                    if a.anchor == "seat":
                        height = 0.0  # a sitter's own frame stays on the floor; its bands start there
                    rigid_levels.setdefault(level, []).append((k, var.instance, parent, offset[0], offset[1], height))
                elif var.kind == "surface":
                    surface_levels.setdefault(level, []).append((k, var.instance, var))
        self._rigid_levels = []
        for level in sorted(set(rigid_levels) | set(surface_levels)):
            rigid = np.array(rigid_levels.get(level, []), dtype=float).reshape(-1, 6)
            entries = surface_levels.get(level, [])
            width = max((len(v.candidates) for _, _, v in entries), default=1)
            cand_parent = np.zeros((len(entries), width), dtype=np.intp)
            cand_row = np.zeros((len(entries), width), dtype=np.intp)
            for e, (_, _, var) in enumerate(entries):
                for c in range(width):
                    parent, row = var.candidates[min(c, len(var.candidates) - 1)]
                    cand_parent[e, c], cand_row[e, c] = parent, row
            self._rigid_levels.append({
                "rigid": (rigid[:, 0].astype(np.intp), rigid[:, 1].astype(np.intp), rigid[:, 2].astype(np.intp),
                          rigid[:, 3], rigid[:, 4], rigid[:, 5]),
                "surface": (np.array([k for k, _, _ in entries], dtype=np.intp),
                            np.array([i for _, i, _ in entries], dtype=np.intp),
                            np.array([v.params.get("surface", -1) for _, _, v in entries], dtype=np.intp),
                            np.array([v.params["sx"] for _, _, v in entries], dtype=np.intp),
                            np.array([v.params["sy"] for _, _, v in entries], dtype=np.intp),
                            np.array([len(v.candidates) for _, _, v in entries], dtype=np.intp),
                            cand_parent, cand_row),
            })

    def _depth(self, k: int, i: int, seen: set) -> int:
        var_index = self.var_of[k, i]
        if var_index < 0:
            return 0
        var = self.variables[var_index]
        if var.kind == "attached":
            parent = self.index[self._attach[(k, self.compiled.instances[i])].parent]
            return 1 + self._depth(k, parent, seen | {i})
        if var.kind == "surface":
            return 1 + max(self._depth(k, p, seen | {i}) for p, _ in var.candidates)
        return 0

    def decode(self, params: np.ndarray) -> np.ndarray:
        """Parameter vectors ``(B, dim)`` -> state batch ``(B, F, N, 5)``."""
        params = np.atleast_2d(params)
        B = params.shape[0]
        state = np.zeros((B, self.n_frames, self.n_instances, 5))
        for column, (f, n, p) in self._direct.items():
            if len(f):
                state[:, f, n, column] = params[:, p]
        rows = np.arange(B)[:, None]
        for level in self._rigid_levels:
            f, child, parent, ox, oy, h = level["rigid"]
            if len(f):
                P = state[:, f, parent]
                c, s = np.cos(P[..., YAW]), np.sin(P[..., YAW])
                state[:, f, child, X] = P[..., X] + c * ox - s * oy
                state[:, f, child, Y] = P[..., Y] + s * ox + c * oy
                state[:, f, child, Z] = P[..., Z] + h
                state[:, f, child, YAW] += P[..., YAW]  # a child's yaw is kept in its parent's frame
            f, child, surface_param, sx_param, sy_param, count, cand_parent, cand_row = level["surface"]
            if len(f):
                choice = np.zeros((B, len(f)), dtype=np.intp)
                multi = surface_param >= 0
                if multi.any():
                    raw = params[:, surface_param[multi]]
                    choice[:, multi] = np.clip(np.floor(raw).astype(np.intp), 0, count[multi] - 1)
                parent = cand_parent[np.arange(len(f)), choice]  # (B, E)
                row = self.surfaces[cand_row[np.arange(len(f)), choice]]  # (B, E, 6)
                P = state[rows, f[None, :], parent]
                lx = row[..., 1] + params[:, sx_param] * row[..., 3]
                ly = row[..., 2] + params[:, sy_param] * row[..., 4]
                c, s = np.cos(P[..., YAW]), np.sin(P[..., YAW])
                state[:, f, child, X] = P[..., X] + c * lx - s * ly
                state[:, f, child, Y] = P[..., Y] + s * lx + c * ly
                state[:, f, child, Z] = P[..., Z] + row[..., 5]
                state[:, f, child, YAW] += P[..., YAW]
        return state

    def supports(self, params: np.ndarray) -> list[dict[str, str]]:
        """Which furniture each surface-bound item rests on, per keyframe, for one parameter vector."""
        out = [dict() for _ in range(self.n_frames)]
        for var in self.variables:
            if var.kind != "surface":
                continue
            c = 0
            if "surface" in var.params:
                c = int(np.clip(np.floor(params[var.params["surface"]]), 0, len(var.candidates) - 1))
            parent = self.compiled.instances[var.candidates[c][0]]
            for k in var.frames:
                out[k][self.compiled.instances[var.instance]] = parent
        return out

    # -- colliders -----------------------------------------------------------------------------------------

    def _related(self, k: int, i: int, j: int) -> bool:
        """Whether two instances belong to one attachment hierarchy in keyframe k (never collide)."""
        def root_chain(x):
            chain = [x]
            while True:
                a = self._attach.get((k, self.compiled.instances[chain[-1]]))
                if a is None:
                    return chain
                chain.append(self.index[a.parent])
        return bool(set(root_chain(i)) & set(root_chain(j)))

    def _build_colliders(self):
        cats = self.compiled.categories
        circles, bands_a, bands_b, band_pairs = [], [], [], []
        seen: set = set()
        for k in range(self.n_frames):
            ids = [i for i in range(self.n_instances) if self.compiled.present[k, i]]
            for x, i in enumerate(ids):
                for j in ids[x + 1:]:
                    if self._related(k, i, j):
                        continue
                    vi, vj = self.variables[self.var_of[k, i]], self.variables[self.var_of[k, j]]
                    # 2D: only placed roots (characters, furniture, loose items); items on surfaces are skipped
                    if vi.kind in ("free", "fixed") and vj.kind in ("free", "fixed"):
                        circles.append((k, i, j, cats[i].radius + cats[j].radius))
                    # 3D: every band pair; held items ride in a hand and are left out
                    if self._held(k, i) or self._held(k, j):
                        continue
                    signature = (self._signature(k, i), self._signature(k, j))
                    if signature in seen:  # the same variables in an earlier keyframe: counted once
                        continue
                    seen.add(signature)
                    for ra in band_rows(cats[i]):
                        for rb in band_rows(cats[j]):
                            band_pairs.append((k, i, j))
                            bands_a.append(ra)
                            bands_b.append(rb)
        c = np.array(circles, dtype=float).reshape(-1, 4)
        self.circle_pairs = CirclePairs(c[:, 0].astype(np.intp), c[:, 1].astype(np.intp), c[:, 2].astype(np.intp),
                                        c[:, 3])
        p = np.array(band_pairs, dtype=np.intp).reshape(-1, 3)
        self.band_pairs = BandPairs(p[:, 0], p[:, 1], p[:, 2], np.array(bands_a, dtype=float).reshape(-1, 7),
                                    np.array(bands_b, dtype=float).reshape(-1, 7))

    def _held(self, k: int, i: int) -> bool:
        a = self._attach.get((k, self.compiled.instances[i]))
        return a is not None and a.anchor == "hand"

    # -- constraints counted once across linked frames ----------------------------------------------------

    def _signature(self, k: int, i: int, position_only: bool = False) -> tuple:
        """The variables that place instance i in keyframe k (its own and its ancestors'). With
        ``position_only``, those that set its position: an attached child's own variable holds only
        its orientation."""
        var = self.variables[self.var_of[k, i]]
        own = (self.var_of[k, i],)
        if var.kind == "attached":
            parent = self.index[self._attach[(k, self.compiled.instances[i])].parent]
            return (() if position_only else own) + self._signature(k, parent)
        if var.kind == "surface":
            return own + tuple(s for p, _ in var.candidates for s in self._signature(k, p))
        return own

    def _build_groups(self):
        """Constraint groups as the solver evaluates them.

        Two reductions: an instance that repeats another frame's instance on the same variables is
        counted once (section 6.2.1), and groups whose closure does not depend on the categories that
        split them (``dist(u.position, v.position)`` is the same for any u) are merged, so one batched
        evaluation serves them all.
        """
        merged: dict[tuple, list] = {}
        for group in self.compiled.groups:
            seen = set()
            keep = []
            u_only, v_only = _position_only(group.expression)
            for m, c in enumerate(group.instances):
                key = (self._signature(c.frame, self.index[c.u], u_only),
                       self._signature(c.frame, self.index[c.v], v_only))
                if key not in seen:
                    seen.add(key)
                    keep.append(m)
            u_dep, v_dep = _category_dependence(group.expression)
            key = (group.template.key, ast.unparse(group.expression), group.D,
                   group.u_category.name if u_dep else None, group.v_category.name if v_dep else None)
            merged.setdefault(key, []).append((group, keep))
        self.groups: list[ConstraintGroup] = []
        for parts in merged.values():
            instances = [group.instances[m] for group, keep in parts for m in keep]
            self.groups.append(_regroup(parts[0][0], instances, self.index))

    def partners(self) -> list[list[tuple[int, int, int, float]]]:
        """Per variable: (frame, own instance, partner instance, reach) for each of its constraints.

        ``reach`` is how far from the partner's position the variable's instance may stand: the
        target distance plus the partner's radius (a boundary distance is measured from its edge).
        """
        cats = self.compiled.categories
        out: list[list] = [[] for _ in self.variables]
        for group in self.groups:
            for c in group.instances:
                u, v = self.index[c.u], self.index[c.v]
                reach = max(group.D, 0.1) + cats[v].radius if group.kind == "position" else 0.8
                for own, other in ((u, v), (v, u)):
                    vi = self.var_of[c.frame, own]
                    out[vi].append((c.frame, own, other, reach))
        return out

    def surface_coordinates(self, params, variables, x, y, frames, state):
        """Local surface coordinates (in [-1, 1]) of the world points (x, y) on each row's chosen surface."""
        sx = np.zeros(len(variables))
        sy = np.zeros(len(variables))
        for r, vi in enumerate(variables):
            var = self.variables[vi]
            c = 0
            if "surface" in var.params:
                c = int(np.clip(np.floor(params[r, var.params["surface"]]), 0, len(var.candidates) - 1))
            parent, row = var.candidates[c]
            surface = self.surfaces[row]
            P = state[r, frames[r], parent]
            dx, dy = x[r] - P[X], y[r] - P[Y]
            cos, sin = np.cos(P[YAW]), np.sin(P[YAW])
            lx, ly = cos * dx + sin * dy, -sin * dx + cos * dy
            sx[r] = np.clip((lx - surface[1]) / surface[3], -1, 1)
            sy[r] = np.clip((ly - surface[2]) / surface[4], -1, 1)
        return sx, sy

    def polish(self, params: np.ndarray, sweeps: int = 2) -> np.ndarray:
        """A deterministic local search on one parameter vector: each variable in turn takes the best of a
        small pattern of nearby values (turns of up to 20 degrees, shifts of up to 5 cm), judged by the
        terms it touches. It never raises the cost: the current value is one of the candidates."""
        x = np.array(params, dtype=float, copy=True)
        turns = np.radians(np.arange(-20, 21, 2.5))
        shifts = np.array([(dx, dy) for dx in (-0.05, -0.02, 0, 0.02, 0.05) for dy in (-0.05, -0.02, 0, 0.02, 0.05)])
        for _ in range(sweeps):
            for vi, var in enumerate(self.variables):
                for roles, pattern in ((("yaw",), turns[:, None]), (("head",), turns[:, None]),
                                       (("x", "y"), shifts), (("sx", "sy"), shifts * 4)):
                    if not all(r in var.params for r in roles):
                        continue
                    columns = [var.params[r] for r in roles]
                    trial = np.repeat(x[None], len(pattern), axis=0)
                    trial[:, columns] += pattern
                    trial = self.clip(trial)
                    cost = self.local_cost(self.decode(trial), vi, 1.0, STAGE_3D)
                    x = trial[int(np.argmin(cost))]
        return x

    # -- incremental evaluation ----------------------------------------------------------------------------

    def _affected(self, vi: int) -> set[tuple[int, int]]:
        """(frame, instance) pairs whose pose changes when variable ``vi`` changes: its own instance in
        its frames and, in each, every instance placed relative to it (sitters, held items, items on it)."""
        var = self.variables[vi]
        out = set()
        for k in var.frames:
            out.add((k, var.instance))
            changed = True
            while changed:
                changed = False
                for i in range(self.n_instances):
                    if (k, i) in out or self.var_of[k, i] < 0:
                        continue
                    if any(s in {self.var_of[k, j] for (kk, j) in out if kk == k}
                           for s in self._signature(k, i)[1:]):
                        out.add((k, i))
                        changed = True
        return out

    def local_terms(self, vi: int):
        """The constraint instances and collider pairs that variable ``vi`` moves (cached)."""
        cache = self.__dict__.setdefault("_local_cache", {})
        if vi in cache:
            return cache[vi]
        affected = self._affected(vi)
        groups = []
        for group in self.groups:
            keep = [m for m, c in enumerate(group.instances)
                    if (c.frame, self.index[c.u]) in affected or (c.frame, self.index[c.v]) in affected]
            if keep:
                groups.append(_regroup(group, [group.instances[m] for m in keep], self.index))
        circles = self.circle_pairs.subset(affected)
        bands = self.band_pairs.subset(affected)
        cache[vi] = (groups, circles, bands)
        return cache[vi]

    def local_cost(self, state: np.ndarray, vi: int, lam: float | None, stage: str) -> np.ndarray:
        """The part of :meth:`cost` that variable ``vi`` can change, for a batch of decoded states."""
        groups, circles, bands = self.local_terms(vi)
        kinds = ("position",) if stage == STAGE_2D else ("position", "orientation")
        total = np.zeros(state.shape[0])
        batch = StateBatch(state)  # read once for all groups, with shared cos/sin
        for group in groups:
            if group.kind in kinds:
                total += group.cost(batch, lam)
        pairs = circles if stage == STAGE_2D else bands
        return total + self.collision_weight * pairs.penetration(state).sum(axis=1)

    def orient_greedily(self, params: np.ndarray, directions: int = 16, sweeps: int = 2) -> np.ndarray:
        """Starting orientations for the fine stage: each variable's yaw (then head) in turn takes the best
        of ``directions`` evenly spaced angles, for every row of the batch at once."""
        X = np.array(params, dtype=float, copy=True)
        B = X.shape[0]
        angles = np.linspace(-np.pi, np.pi, directions, endpoint=False)
        for _ in range(sweeps):
            for vi, var in enumerate(self.variables):
                for role in ("yaw", "head"):
                    if role not in var.params:
                        continue
                    p = var.params[role]
                    trial = np.repeat(X, directions, axis=0)
                    values = np.tile(angles, B)
                    if role == "head":
                        values = np.clip(values, -HEAD_LIMIT, HEAD_LIMIT)
                    trial[:, p] = values
                    cost = self.local_cost(self.decode(trial), vi, 1.0, STAGE_3D).reshape(B, directions)
                    X[:, p] = values.reshape(B, directions)[np.arange(B), np.argmin(cost, axis=1)]
        return X

    # -- cost ----------------------------------------------------------------------------------------------

    def constraint_cost(self, state: np.ndarray, lam: float | None, stage: str) -> np.ndarray:
        kinds = ("position",) if stage == STAGE_2D else ("position", "orientation")
        total = np.zeros(state.shape[0])
        for group in self.groups:
            if group.kind in kinds:
                total += group.cost(state, lam)
        return total

    def collision_depth(self, state: np.ndarray, stage: str) -> np.ndarray:
        """(B, P) penetration depth per collider pair of the stage."""
        pairs = self.circle_pairs if stage == STAGE_2D else self.band_pairs
        return pairs.penetration(state)

    def cost(self, params: np.ndarray, lam: float | None = 1.0, stage: str = STAGE_3D) -> np.ndarray:
        """Total cost ``(B,)``: weighted constraint costs (Eq. 6, Eq. 7) plus collision penetration."""
        state = self.decode(params)
        penetration = self.collision_depth(state, stage).sum(axis=1)
        return self.constraint_cost(state, lam, stage) + self.collision_weight * penetration

    def stage_report(self, state: np.ndarray, stage: str) -> list[tuple]:
        """(constraint instance, cost, satisfied) of every constraint a stage optimises, in one state."""
        kinds = ("position",) if stage == STAGE_2D else ("position", "orientation")
        return [(c, cost, cost <= TOLERANCE[c.kind]) for c, cost, _ in self.compiled.report(state) if c.kind in kinds]

    def met(self, params: np.ndarray, stage: str) -> np.ndarray:
        """Whether every constraint of the stage is within tolerance and nothing collides: ``(B,)``."""
        state = self.decode(params)
        kinds = ("position",) if stage == STAGE_2D else ("position", "orientation")
        ok = np.ones(state.shape[0], dtype=bool)
        for group in self.groups:
            if group.kind in kinds:
                ok &= (group.costs(state, 1.0) <= TOLERANCE[group.kind]).all(axis=1)
        depth = self.collision_depth(state, stage)
        return ok & (depth <= COLLISION_TOLERANCE).all(axis=1)

    def clip(self, params: np.ndarray) -> np.ndarray:
        """Wrap angles into (-π, π] and clip everything else into bounds."""
        out = np.array(params, dtype=float, copy=True)
        out[..., self.circular] = (out[..., self.circular] + np.pi) % (2 * np.pi) - np.pi
        return np.clip(out, self.lower, self.upper)

    # -- moves ---------------------------------------------------------------------------------------------

    def movable(self, stage: str) -> np.ndarray:
        """Variables a stage may move: positions in 2D; anything with parameters in 3D."""
        keep = []
        for vi, var in enumerate(self.variables):
            has_position = any(r in var.params for r in ("x", "sx"))
            if stage == STAGE_2D and has_position or stage == STAGE_3D and var.params:
                keep.append(vi)
        return np.array(keep, dtype=np.intp)

    def random_params(self, rng: np.random.Generator, batch: int, stage: str) -> np.ndarray:
        """Random start: uniform in bounds; in 2D only furniture has an orientation other than 0."""
        X0 = rng.uniform(self.lower, self.upper, size=(batch, self.dim))
        if stage == STAGE_2D:  # only furniture turns in 2D (its boundary carries position constraints)
            cats = self.compiled.categories
            still = [d.role == "head" or d.role == "yaw" and
                     cats[self.variables[d.variable].instance].kind != "furniture" for d in self.dims]
            X0[:, still] = 0.0
        return X0


_POSE_ONLY = {"position", "p", "forward", "head_forward"}


def _position_only(expression) -> tuple[bool, bool]:
    """Whether an expression reads nothing of u (and of v) but its position."""
    used = {"u": set(), "v": set()}
    for node in ast.walk(expression):
        if isinstance(node, ast.Attr) and isinstance(node.target, ast.Name):
            used[node.target.name].add(node.name)
    return used["u"] <= {"position", "p"}, used["v"] <= {"position", "p"}


def _category_dependence(expression) -> tuple[bool, bool]:
    """Whether an expression's value depends on u's and on v's category (geometry, anchors, sizes)."""
    depends = {"u": False, "v": False}
    for node in ast.walk(expression):
        if isinstance(node, ast.Attr) and isinstance(node.target, ast.Name) and node.name not in _POSE_ONLY:
            depends[node.target.name] = True
    return depends["u"], depends["v"]


def _regroup(group: ConstraintGroup, instances: list, index: dict[str, int]) -> ConstraintGroup:
    """A group of the same template and closure over other constraint instances."""
    if instances == group.instances:
        return group
    out = replace(group, instances=list(instances))
    out.finalise(index)
    return out
