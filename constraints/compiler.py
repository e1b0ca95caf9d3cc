"""Compile a spec and a keyframe sequence into constraint instances with vectorised cost closures.

One :class:`ConstraintGroup` per (template, category of u, category of v, rules applied): every
instance in a group shares one closure, evaluated over a whole batch of states at once, for d(u, v)
or s(u, v); :meth:`ConstraintGroup.costs` turns those into position costs with :func:`position_cost`
(Eq. 6; :func:`separation_cost` for an ``at least`` template) and orientation costs with
:func:`orientation_cost` (Eq. 7), the only implementations of the equations the solver runs.
Attachments (section 6.1.3) are not costs but hard links for the solver, listed in
:attr:`CompiledConstraints.attachments`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from constraints import geometry as geo
from constraints.errors import CompileError, edge_where
from constraints.evaluate import compile_batch, static_value
from dsl import ast
from dsl.descriptions import attachments, edge_facts, top_meant, violations
from dsl.errors import did_you_mean
from dsl.geometry import Room
from dsl.spec import LIE, Category, Spec, Template
from snippet.model import KeyframeDescription
from snippet.state import COLUMNS, HEAD, YAW


def position_cost(d, D, lam=1.0):
    """Eq. 6: ``C_p = max(1 - exp(λD - d), 0)``: zero while ``d <= λD``, approaching 1 beyond.

    Examples
    --------
    >>> float(position_cost(0.3, 0.4)), round(float(position_cost(1.4, 0.4)), 6)
    (0.0, 0.632121)
    >>> round(float(position_cost(1.4, 0.4, lam=2.0)), 6)  # relaxed: the target becomes 0.8
    0.451188
    """
    # exp(x) >= 1 for x >= 0, where the max(., 0) gives 0: clipping the exponent at 0 gives the same
    # cost without overflow, and 1 - exp(0) is exactly 0. This is the one implementation: the compiled
    # groups (ConstraintGroup.costs) call it on their (B, M) values, so the steps after the first work
    # in place on the one new array (never on ``d``); a scalar ``d`` gives a scalar
    cost = np.subtract(lam * D, d, dtype=float)
    out = cost if isinstance(cost, np.ndarray) else None
    cost = np.minimum(cost, 0.0, out=out)
    cost = np.exp(cost, out=out)
    return np.subtract(1.0, cost, out=out)


def separation_cost(d, D, lam=1.0):
    """Eq. 6 turned round, for a position template with ``at least: true``: ``C_p = max(1 - exp(d - D/λ), 0)``:
    zero while ``d >= D/λ`` (u keeps at least D from v), approaching 1 as d falls to 0 and below.

    λ divides rather than multiplies D so that relaxing (λ > 1, section 6.2.1) asks for less here too.

    Examples
    --------
    >>> float(separation_cost(0.6, 0.5)), round(float(separation_cost(0.2, 0.5)), 6)
    (0.0, 0.259182)
    >>> float(separation_cost(0.3, 0.5, lam=2.0))  # relaxed: the bound becomes 0.25
    0.0
    """
    # as position_cost: clip the exponent at 0 (d beyond D/λ) and work in place on the one new array
    cost = np.subtract(d, D / lam, dtype=float)
    out = cost if isinstance(cost, np.ndarray) else None
    cost = np.minimum(cost, 0.0, out=out)
    cost = np.exp(cost, out=out)
    return np.subtract(1.0, cost, out=out)


def orientation_cost(s):
    """Eq. 7: ``C_o = (1 - s) / 2`` with the suitability s clipped to [-1, 1].

    >>> float(orientation_cost(1.0)), float(orientation_cost(0.0)), float(orientation_cost(-1.0))
    (0.0, 0.5, 1.0)
    """
    # the one implementation (ConstraintGroup.costs calls it): in place after the clip, which copies
    cost = np.clip(s, -1.0, 1.0)
    out = cost if isinstance(cost, np.ndarray) and cost.dtype == float else None
    cost = np.subtract(1.0, cost, out=out)
    return np.multiply(cost, 0.5, out=out)


@dataclass(frozen=True)
class ConstraintInstance:
    """One constraint: a template applied to an edge (explicit or implicit) in one keyframe."""

    frame: int
    u: str
    v: str
    edge: str
    template: str  # the template's name
    kind: str
    implicit: str | None = None  # the implicit rule that added the edge, if any
    v_frame: int | None = None  # v's keyframe where it is not ``frame`` (a placement between keyframes)

    @property
    def frame_of_v(self) -> int:
        return self.frame if self.v_frame is None else self.v_frame


@dataclass(frozen=True)
class Attachment:
    """A hard link (section 6.1.3): ``child`` follows ``parent`` in ``frame``."""

    frame: int
    child: str
    parent: str
    anchor: str  # seat | hand | top | position | floor | under
    free: bool  # the child slides on the parent's top surface rather than being fixed to it
    edge: str
    hand: int = 0  # anchor hand: which of the parent's hands (Category.hands) holds the child; anchor seat: which
    # of its seats (Category.seats) the child sits on
    top: str | None = None  # anchor top: which of the parent's tops (None: any of them, the solver picks; top_meant)


class StateBatch:
    """A batch of states ``(B, F, N, 5)`` prepared once for all the groups that evaluate it.

    Each group reads the poses of its instances, and one pose (a table in a keyframe) is read by
    many groups. Here every column is stored transposed, ``(F * N, B)``, so that a group's gather
    copies whole contiguous rows, and the cosine and sine of a pose's yaw are computed once, when a
    group first needs them, for every group after it. The groups then compute on ``(M, B)`` arrays.
    The batch copies the state: changing the state array afterwards does not change the batch.
    """

    _BLOCK = 32  # pose rows transposed per step: small enough for the cache

    def __init__(self, state: np.ndarray):
        state = np.asarray(state, dtype=float)
        if state.ndim != 4 or state.shape[3] != COLUMNS:
            raise ValueError(f"a state batch has shape (B, F, N, {COLUMNS}), not {state.shape}")
        self.shape = state.shape
        batch, frames, n, columns = state.shape
        rows = state.reshape(batch, frames * n, columns)
        self.table = np.empty((columns, frames * n, batch))
        for start in range(0, frames * n, self._BLOCK):
            self.table[:, start:start + self._BLOCK] = rows[:, start:start + self._BLOCK].transpose(2, 1, 0)
        self._trig: dict[bool, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def column(self, k: int, rows: np.ndarray) -> np.ndarray:
        return self.table[k].take(rows, axis=0)

    def cos_sin(self, rows: np.ndarray, unique_rows: np.ndarray, head: bool):
        """Cosine and sine of the yaw (with ``head``: body plus head yaw) of pose rows: ``(M, B)`` each."""
        entry = self._trig.get(head)
        if entry is None:
            shape = self.table.shape[1:]
            entry = self._trig[head] = (np.empty(shape), np.empty(shape), np.zeros(shape[0], dtype=bool))
        cos, sin, done = entry
        missing = unique_rows[~done[unique_rows]]
        if len(missing):
            yaw = self.table[YAW][missing]
            if head:
                yaw += self.table[HEAD][missing]
            cos[missing] = np.cos(yaw)
            sin[missing] = np.sin(yaw)
            done[missing] = True
        return cos.take(rows, axis=0), sin.take(rows, axis=0)


class _Side:
    """Where one side (u or v) of a group's instances lives in a state batch."""

    def __init__(self, frames: np.ndarray, index: np.ndarray, n_instances: int):
        self.rows = frames * n_instances + index  # (keyframe, instance) pose rows
        self.offsets = self.rows * COLUMNS  # positions in a flattened state row (F * N * 5,)
        unique, inverse = np.unique(self.rows, return_inverse=True)
        self.unique_rows = unique
        # each column's positions, made once: a solver reads them at every evaluation
        self.columns = tuple(self.offsets + k for k in range(COLUMNS))
        self.unique_columns = tuple(unique * COLUMNS + k for k in range(COLUMNS))
        # several instances of the group may share a pose (one table, many plates on it): their
        # cosines and sines are computed once and then copied
        self.shared = len(unique) < len(self.rows)
        self.inverse = inverse.reshape(-1)


class _BatchPoses(geo.Poses):
    """The poses of one side of a group read from a :class:`StateBatch`: ``(M, B)`` arrays."""

    def __init__(self, batch: StateBatch, side: _Side):
        self.batch = batch
        self.side = side

    def column(self, k: int) -> np.ndarray:
        return self.batch.column(k, self.side.rows)

    @geo.lazy
    def cos_sin(self):
        return self.batch.cos_sin(self.side.rows, self.side.unique_rows, False)

    @geo.lazy
    def head_cos_sin(self):
        return self.batch.cos_sin(self.side.rows, self.side.unique_rows, True)


class _GatheredPoses(geo.Poses):
    """The poses of one side of a group gathered from a C-ordered state batch: ``(B, M)`` arrays."""

    def __init__(self, flat: np.ndarray, side: _Side):
        self.flat = flat  # (B, F * N * 5)
        self.side = side

    def column(self, k: int) -> np.ndarray:
        return self.flat.take(self.side.columns[k], axis=1)

    def _trig(self, angle):
        side = self.side
        if not side.shared:
            yaw = angle(self.column)
            return np.cos(yaw), np.sin(yaw)
        yaw = angle(lambda k: self.flat.take(side.unique_columns[k], axis=1))
        return np.cos(yaw).take(side.inverse, axis=1), np.sin(yaw).take(side.inverse, axis=1)

    @geo.lazy
    def cos_sin(self):
        return self._trig(lambda column: column(YAW))

    @geo.lazy
    def head_cos_sin(self):
        return self._trig(lambda column: column(YAW) + column(HEAD))


@dataclass
class ConstraintGroup:
    """Instances of one template between one pair of categories, evaluated together."""

    template: Template
    u_category: Category
    v_category: Category
    expression: ast.Node  # d or s after the spec's rules
    D: float
    instances: list[ConstraintInstance] = field(default_factory=list)
    room: Room | None = None  # the spec's room, which the names room and walls stand for
    frames: np.ndarray = None
    v_frames: np.ndarray = None  # v's keyframes: ``frames`` but for a placement between keyframes
    u_index: np.ndarray = None
    v_index: np.ndarray = None
    _fn: object = None
    _n_instances: int = field(default=0, repr=False)
    _u_side: _Side = field(default=None, repr=False)
    _v_side: _Side = field(default=None, repr=False)

    @property
    def kind(self) -> str:
        return self.template.kind

    @property
    def tolerance(self) -> float:
        """The largest cost at which an instance counts as met (the template's ``tolerance``)."""
        return self.template.cost_tolerance

    def finalise(self, index: dict[str, int]):
        self.frames = np.array([c.frame for c in self.instances], dtype=np.intp)
        self.v_frames = np.array([c.frame_of_v for c in self.instances], dtype=np.intp)
        self.u_index = np.array([index[c.u] for c in self.instances], dtype=np.intp)
        self.v_index = np.array([index[c.v] for c in self.instances], dtype=np.intp)
        self._n_instances = len(index)
        self._u_side = _Side(self.frames, self.u_index, self._n_instances)
        self._v_side = _Side(self.v_frames, self.v_index, self._n_instances)
        if self._fn is None:  # a group made from another (dataclasses.replace: other instances) keeps its closure
            self._fn = compile_batch(self.expression, self.u_category, self.v_category, self.room)

    def subset(self, at) -> ConstraintGroup:
        """The group of its instances at the ascending positions ``at``: the same template and closure, its arrays
        sliced rather than made again from the instances (a solver's move reaches a few instances of many groups,
        and builds that group once per stage and kind of move)."""
        at = np.asarray(at, dtype=np.intp)
        if len(at) == len(self.instances):
            return self
        out = replace(self, instances=[self.instances[m] for m in at])
        out.frames, out.v_frames, out.u_index, out.v_index = (values[at] for values in
                                                              (self.frames, self.v_frames, self.u_index, self.v_index))
        out._u_side = _Side(out.frames, out.u_index, out._n_instances)
        out._v_side = _Side(out.v_frames, out.v_index, out._n_instances)
        return out

    def _evaluate(self, state: np.ndarray | StateBatch) -> tuple[np.ndarray, bool]:
        """The closure's values and whether they are laid out ``(M, B)`` (from a :class:`StateBatch`)."""
        if isinstance(state, StateBatch):
            self._check_shape(state.shape)
            return self._fn(_BatchPoses(state, self._u_side), _BatchPoses(state, self._v_side)), True
        state = np.asarray(state, dtype=float)
        self._check_shape(state.shape)
        if state.flags.c_contiguous:
            flat = state.reshape(state.shape[0], -1)
            return self._fn(_GatheredPoses(flat, self._u_side), _GatheredPoses(flat, self._v_side)), False
        return self._fn(geo.ArrayPoses(state[:, self.frames, self.u_index]),
                        geo.ArrayPoses(state[:, self.v_frames, self.v_index])), False

    def _check_shape(self, shape):
        if len(shape) != 4 or shape[2:] != (self._n_instances, COLUMNS):
            raise ValueError(f"a state batch has shape (B, F, {self._n_instances}, {COLUMNS}), not {shape}")

    def values(self, state: np.ndarray | StateBatch) -> np.ndarray:
        """d(u, v) or s(u, v) for every state and instance: ``(B, M)``."""
        values, transposed = self._evaluate(state)
        shape = (state.shape[0], len(self.instances))
        if transposed and np.ndim(values) == 2:
            values = values.T
        return np.broadcast_to(values, shape)

    def costs(self, state: np.ndarray | StateBatch, lam: float | None = None) -> np.ndarray:
        """Unweighted cost of every instance: ``(B, M)``; ``lam`` overrides the template's λ."""
        values = self.values(state)
        if self.kind == "position":
            if self.template.at_least:  # Eq. 6 turned round: u keeps at least D from v
                return separation_cost(values, self.D, self.template.lam if lam is None else lam)
            return position_cost(values, self.D, self.template.lam if lam is None else lam)  # Eq. 6
        return orientation_cost(values)  # Eq. 7

    def cost(self, state: np.ndarray | StateBatch, lam: float | None = None) -> np.ndarray:
        """Weighted total over the group's instances: ``(B,)``."""
        return self.template.weight * self.costs(state, lam).sum(axis=1)


@dataclass
class CompiledConstraints:
    """Everything the solver needs from a spec and a keyframe sequence, and nothing about syntax."""

    spec: Spec
    keyframes: tuple[KeyframeDescription, ...]
    instances: list[str]  # node ids; the N axis of a state batch
    categories: list[Category]  # per instance
    groups: list[ConstraintGroup]
    attachments: list[Attachment]
    present: np.ndarray  # (F, N) bool: which instances exist in which keyframe
    lying: np.ndarray | None = None  # (F, N) bool: characters a `lie` attachment lays on a bed; None: nobody lies

    @property
    def n_frames(self) -> int:
        return len(self.keyframes)

    def category(self, k: int, i: int) -> Category:
        """The geometry of instance i in keyframe k: its category's, or, where it lies on a bed, its lying body's
        (:attr:`dsl.spec.Category.lying_posture`: its footprint, band, head and hands lying down)."""
        category = self.categories[i]
        if self.lying is not None and self.lying[k, i]:
            return category.lying_posture
        return category

    @property
    def constraints(self) -> list[ConstraintInstance]:
        return [c for g in self.groups for c in g.instances]

    def cost(self, state: np.ndarray, lam: float | None = None,
             kinds: Sequence[str] = ("position", "orientation")) -> np.ndarray:
        """Total weighted cost ``(B,)`` of a batch of states ``(B, F, N, 5)``."""
        batch = state if isinstance(state, StateBatch) else StateBatch(state)  # read once for every group
        total = np.zeros(batch.shape[0])
        for group in self.groups:
            if group.kind in kinds:
                total += group.cost(batch, lam)
        return total

    def report(self, state: np.ndarray, lam: float | None = None, tolerance: float | None = None):
        """Per-constraint costs of one state ``(F, N, 5)``: a list of (instance, cost, satisfied), satisfied
        within ``tolerance`` (a cost), or by default within each template's own tolerance."""
        batch = np.asarray(state, dtype=float)[None]
        rows = []
        for group in self.groups:
            costs = group.costs(batch, lam)[0]
            limit = group.tolerance if tolerance is None else tolerance
            rows.extend((c, float(x), bool(x <= limit)) for c, x in zip(group.instances, costs, strict=True))
        return rows

    def zero_state(self, batch: int = 1) -> np.ndarray:
        return np.zeros((batch, self.n_frames, len(self.instances), 5))

    def subset(self, instances: Sequence[int], constrained: Sequence[int] | None = None) -> CompiledConstraints:
        """The snippet of only some instances (indices, ascending), in every keyframe: their nodes, the edges
        between them, the attachments of their children; the constraint instances of those of ``constrained``
        (default: all of them), so that the others are there only to be kept clear of (a group's neighbours,
        pinned where they were placed: :mod:`solver.decompose`). Every constraint of a kept instance must be
        between kept instances."""
        keep = [self.instances[i] for i in instances]
        kept = set(keep)
        ruled = kept if constrained is None else {self.instances[i] for i in constrained}
        index = {node_id: i for i, node_id in enumerate(keep)}
        keyframes = tuple(KeyframeDescription(tuple(n for n in frame.nodes if n.id in kept),
                                              tuple(e for e in frame.edges if e.source in kept and e.target in kept))
                          for frame in self.keyframes)
        groups = []
        for group in self.groups:
            mine = [c for c in group.instances if c.u in ruled]
            if any(c.v not in ruled for c in mine):
                raise ValueError("a kept constraint instance reaches an instance that is not kept")
            if mine:
                part = replace(group, instances=mine)
                part.finalise(index)
                groups.append(part)
        attachments = [a for a in self.attachments if a.child in kept]
        columns = np.asarray(instances, dtype=np.intp)
        lying = None if self.lying is None else self.lying[:, columns]
        return CompiledConstraints(self.spec, keyframes, keep, [self.categories[i] for i in instances], groups,
                                   attachments, self.present[:, columns], lying)


def compile_constraints(spec: Spec, keyframes: Sequence[KeyframeDescription]) -> CompiledConstraints:
    """Check keyframe descriptions against the spec and compile their constraints.

    Raises :class:`~constraints.errors.CompileError` naming the keyframe, node or edge that does not
    fit (unknown category, a status used as an interaction, an edge the spec does not allow).
    """
    keyframes = tuple(keyframes)
    if not keyframes:
        raise CompileError("the keyframe sequence is empty", "$.keyframes")
    instances: dict[str, Category] = {}
    for k, frame in enumerate(keyframes):
        _check_frame(spec, frame, k, instances)
    ids = list(instances)
    index = {node_id: i for i, node_id in enumerate(ids)}
    present = np.zeros((len(keyframes), len(ids)), dtype=bool)
    for k, frame in enumerate(keyframes):
        for node in frame.nodes:
            present[k, index[node.id]] = True

    lying = _lying(spec, keyframes, index)
    groups: dict[tuple, ConstraintGroup] = {}
    attachments: list[Attachment] = []
    for k in range(len(keyframes)):
        for u, v, category, implicit in _edges_with_implicit(spec, keyframes, k):
            cu, cv = instances[u], instances[v]
            edge = spec.edges[category]
            facts = edge_facts(keyframes, k, u, v)
            if implicit is not None and spec.condition(edge.when, cu, cv, facts) is False:
                continue  # an implied edge the category does not allow here: the rule does not apply
            if spec.condition(edge.when, cu, cv, facts) is False:
                raise CompileError(f"the spec does not allow {category!r} from a {cu.name!r} to a {cv.name!r} "
                                   f"(when: {ast.unparse(edge.when)})", *edge_where(keyframes[k], k, u, v, category))
            for template in edge.templates:
                if not spec.condition(template.when, cu, cv, facts):
                    continue
                if template.kind == "attachment":
                    child, parent = (v, u) if template.parent == "u" else (u, v)
                    top = top_meant(template, cu if template.parent == "u" else cv)
                    attachments.append(Attachment(k, child, parent, template.anchor, template.free, category, top=top))
                    continue
                d, s = spec.bind(template, cu, cv, facts)
                expression = d if template.kind == "position" else s
                key = (category, template.name, cu.name, cv.name, ast.unparse(expression))
                pu, pv = cu, cv  # the geometry the closure reads: a lying character's is its lying body's
                if lying is not None and (lying[k, index[u]] or lying[k, index[v]]):
                    pu = cu.lying_posture if lying[k, index[u]] else cu
                    pv = cv.lying_posture if lying[k, index[v]] else cv
                    key += ("lying", bool(lying[k, index[u]]), bool(lying[k, index[v]]))
                _group(groups, key, template, pu, pv, expression).instances.append(
                    ConstraintInstance(k, u, v, category, template.name, template.kind, implicit))
        # placement: where each instance stands on its own (a shelf with its back to a wall), u = v; furniture
        # keeps one pose through the snippet, so its placement is one constraint, where it first appears
        for node in keyframes[k].nodes:
            category = instances[node.id]
            if category.kind == "furniture" and k and present[:k, index[node.id]].any():
                continue
            for template in spec.placement_for(category):
                before = None
                if template.between:  # v is u in the keyframe before: only where it was there
                    if category.kind == "furniture" or not k or not present[k - 1, index[node.id]]:
                        continue
                    before = k - 1
                expression = template.d if template.kind == "position" else template.s
                key = ("placement", template.edge, template.name, category.name)
                _group(groups, key, template, category, category, expression).instances.append(
                    ConstraintInstance(k, node.id, node.id, template.edge, template.name, template.kind,
                                       v_frame=before))
    _check_attachments(attachments, keyframes)
    attachments = _assign_hands(attachments, instances)
    for group in groups.values():
        group.room = spec.room
        group.finalise(index)
    return CompiledConstraints(spec, keyframes, ids, [instances[i] for i in ids], list(groups.values()),
                               attachments, present, lying)


def _lying(spec: Spec, keyframes: Sequence[KeyframeDescription], index: dict[str, int]) -> np.ndarray | None:
    """``(F, N)``: where a character lies (the child of a ``lie`` link, :func:`dsl.descriptions.attachments`);
    None in a snippet where nobody does (a spec without a place to lie never looks)."""
    if not any(t.kind == "attachment" and t.anchor == LIE for t in spec.templates):
        return None
    out = np.zeros((len(keyframes), len(index)), dtype=bool)
    for k in range(len(keyframes)):
        for link in attachments(spec, keyframes, k):
            if link.anchor == LIE:
                out[k, index[link.child]] = True
    return out if out.any() else None


def _group(groups: dict[tuple, ConstraintGroup], key: tuple, template: Template, u: Category, v: Category,
           expression: ast.Node) -> ConstraintGroup:
    """The group of ``key``, made on first use with the template's target distance for the pair."""
    group = groups.get(key)
    if group is None:
        D = static_value(template.D_expr, u, v) if template.D_expr is not None else template.D
        group = groups[key] = ConstraintGroup(template, u, v, expression, D)
    return group


def _check_frame(spec: Spec, frame: KeyframeDescription, k: int, instances: dict[str, Category]):
    for i, node in enumerate(frame.nodes):
        where = f"$.keyframes[{k}].nodes[{i}]"
        if node.category not in spec.categories:
            raise CompileError(f"node {node.id!r}: unknown category {node.category!r} in venue "
                               f"{spec.venue!r}; {did_you_mean(node.category, spec.categories)}", where)
        previous = instances.get(node.id)
        if previous is not None and previous.name != node.category:
            raise CompileError(f"node {node.id!r} is a {node.category!r} here but a {previous.name!r} in an "
                               "earlier keyframe", where)
        instances[node.id] = spec.categories[node.category]
    for edge in frame.edges:
        for category in sorted(edge.categories):
            where = edge_where(frame, k, edge.source, edge.target, category)
            if category not in spec.edges:
                raise CompileError(f"unknown edge category {category!r}; {did_you_mean(category, spec.edges)}",
                                   *where)
            is_status = spec.edges[category].is_self
            if is_status and not edge.is_self:
                raise CompileError(f"{category!r} is a status and only goes on a self edge ({edge.source} -> "
                                   f"{edge.source})", *where)
            if edge.is_self and not is_status:
                raise CompileError(f"{category!r} is an interaction and cannot be a self edge", *where)
            status = spec.edges[category]
            if is_status and status.when is not None:
                node = spec.categories[frame.node(edge.source).category]
                if spec.condition(status.when, node, node) is False:
                    raise CompileError(f"the status {category!r} does not apply to a {node.name!r} "
                                       f"(when: {ast.unparse(status.when)})", *where)


def _edges_with_implicit(spec: Spec, keyframes, k: int):
    """The interactions of keyframe k, then the implicit ones the spec's rules add (section 6.1.1)."""
    frame = keyframes[k]
    for u, v, category in frame.interactions():
        yield u, v, category, None
    if not spec.implicit:
        return
    added = set()
    nodes = frame.nodes
    interactions = list(frame.interactions())
    for rule in spec.implicit:
        for nu in nodes:
            # whose edges the rule reads: u's own, or with `via`, those of each w with an edge w -> u of that category
            readers = [nu.id] if rule.via is None else [w for w, x, c in interactions if x == nu.id and c == rule.via]
            for nv in nodes:
                if nu.id == nv.id or frame.has(nu.id, nv.id, rule.add) or (nu.id, nv.id, rule.add) in added:
                    continue
                cu, cv = spec.categories[nu.category], spec.categories[nv.category]
                if any(w != nv.id and spec.condition(rule.when, cu, cv, edge_facts(keyframes, k, w, nv.id))
                       for w in readers):
                    added.add((nu.id, nv.id, rule.add))
                    yield nu.id, nv.id, rule.add, rule.name


def check_descriptions(spec: Spec, keyframes: Sequence[KeyframeDescription]) -> None:
    """Refuse keyframe descriptions that break one of the spec's description rules (a sitter has a seat, two
    hands at most ...: :mod:`dsl.descriptions`) with a :class:`CompileError` naming the keyframe, the node
    and the rule.

    What validates a description calls it after :func:`compile_constraints` (``snippet compile
    --keyframes``, ``snippet instantiate``, every sample ``snippet run`` and a session draw); what only
    shows or animates a snippet that exists does not, and ``snippet check`` reports the same rules as
    failures of its verdict.
    """
    keyframes = tuple(keyframes)
    for k, frame in enumerate(keyframes):
        broken = violations(spec, frame, attachments(spec, keyframes, k), k)
        if broken:
            more = f" (and {len(broken) - 1} more in this keyframe)" if len(broken) > 1 else ""
            raise CompileError(f"keyframe {k + 1}: {broken[0].message}{more}", f"$.keyframes[{k}]")


def _assign_hands(attachments: list[Attachment], categories: dict[str, Category]) -> list[Attachment]:
    """Which hand holds each held item, and which seat each sitter takes (``Attachment.hand``): the one it had
    in the keyframe before, else a free one (the first free of the parent's ``hands`` or ``seats``, children in id
    order); an item of a category that ``stacks`` joins a hand that holds its category already. With every hand
    or seat taken, the least loaded (and the description rules usually refuse it)."""
    out = list(attachments)
    before: dict[tuple[str, str, str], int] = {}
    for k in sorted({a.frame for a in attachments}):
        now: dict[tuple[str, str, str], int] = {}
        for anchor in ("hand", "seat"):
            linked = [(n, a) for n, a in enumerate(out) if a.frame == k and a.anchor == anchor]
            for parent in dict.fromkeys(a.parent for _, a in linked):
                children = sorted(((n, a) for n, a in linked if a.parent == parent),
                                  key=lambda item: ((anchor, item[1].child, parent) not in before, item[1].child))
                slots = categories[parent].hands if anchor == "hand" else categories[parent].seats
                count = max(len(slots), 1)
                load: dict[int, list[str]] = {h: [] for h in range(count)}
                for n, a in children:
                    kind = categories[a.child]
                    slot = before.get((anchor, a.child, parent))
                    if slot is None or slot >= count or (load[slot] and not (kind.stacks and kind.name in load[slot])):
                        piles = [h for h in range(count) if kind.stacks and kind.name in load[h]]
                        free = [h for h in range(count) if not load[h]]
                        slot = (piles or free or [min(range(count), key=lambda h: len(load[h]))])[0]
                    load[slot].append(kind.name)
                    now[(anchor, a.child, parent)] = slot
                    out[n] = replace(a, hand=slot)
        before = now
    return out


def _check_attachments(attachments: list[Attachment], keyframes: Sequence[KeyframeDescription]):
    parents: dict[tuple[int, str], Attachment] = {}
    for a in attachments:
        key = (a.frame, a.child)
        other = parents.get(key)
        if other is not None and other.parent != a.parent:
            frame = keyframes[a.frame]  # the second link's edge: either way round, as its template's parent says
            source, target = next(((e.source, e.target) for e in frame.edges if {e.source, e.target} ==
                                   {a.child, a.parent} and a.edge in e.categories), (a.parent, a.child))
            raise CompileError(f"{a.child!r} is attached to both {other.parent!r} ({other.edge}) and "
                               f"{a.parent!r} ({a.edge}) in one keyframe",
                               *edge_where(frame, a.frame, source, target, a.edge))
        if other is not None and LIE in (a.anchor, other.anchor) and a.anchor != other.anchor:
            frame = keyframes[a.frame]
            raise CompileError(f"{a.child!r} both lies on and is attached to {a.parent!r} ({other.edge} and "
                               f"{a.edge}) in one keyframe: one lies on a bed, or sits on it, not both",
                               *edge_where(frame, a.frame, a.child, a.parent, a.edge))
        parents[key] = a
    # an attachment cycle (a holds b, b holds a) cannot be merged into one hierarchy
    for (frame, child), a in parents.items():
        seen = {child}
        node = a.parent
        while (frame, node) in parents:
            if node in seen:
                raise CompileError(f"attachments form a cycle through {node!r}", f"$.keyframes[{frame}].edges")
            seen.add(node)
            node = parents[(frame, node)].parent
