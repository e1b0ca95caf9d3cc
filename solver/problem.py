"""The instantiation problem (section 6.2): variables, their decoding into poses, a batched cost.

Backends work on this object: a flat parameter vector per state (``dim``, bounds ``lower``/``upper``,
``random_params(rng, batch, stage)``, ``clip``), its decoding into poses (``decode``), a batched cost
``cost(X, lam, stage)`` (Eq. 6 and Eq. 7 through the compiled groups, plus collisions) and its terms
(``term_costs``, and their incremental form, below). The problem proposes no moves: the annealer's
proposals (:class:`solver.backends._Moves`) are built from what it tells about its variables
(``variables``, ``movable(stage)``, ``partners()``, ``children(vi)``), and the backends read nothing
of the spec themselves but which instances are furniture (``compiled.categories``).

Variables. An instance gets one pose variable per *run*: consecutive keyframes in which its
interactions (edges in and out, and its attachment) stay the same, so one move moves it in all of
them (cross-frame links, section 6.2.1); furniture keeps one variable for the whole snippet. An
attached child (a sitter on a chair, an item in a hand) has no position of its own: it is placed at
its parent's anchor (a held item at the hand the compiler gave it, ``Attachment.hand``; an item on an
item on top of it, at the parent's height); in the fine stage it keeps its own orientation (section
6.1.3), kept relative to the parent's so that turning a chair turns its sitter; a character lying on a bed
(``anchor: lie``) lies along it at its mattress, turned as the bed's place to lie says, with no turn of its
own, and its colliders are its lying body (``CompiledConstraints.category``). A child ``above`` a
furniture (or ``free`` in a container), and any child on an item's top (glasses on a tray), slides on the
parent's top surface in the parent's frame, on the top its link names (else any of them, or the first where it
is not free); a movable item attached to nobody is bound to one of the top surfaces the spec allows, of
furniture or of items (and the room's floor, where its surface rule names the floor) and may jump between
them, never onto what rests on it, a top with a ``capacity`` is offered to no more items than it has room
for, a top with a ``headroom`` to no item taller than that, and no top to an item whose footprint fits it at no
turn (:meth:`Problem._resting_places`). Either way its
centre
ranges over the top's box shrunk by its footprint's extent at its turn, and a turn at which it would not
fit becomes the nearest one at which it does, so that the whole footprint stays on the top; with no
constraint that turns it, it lies square to the top. A child ``under`` a furniture slides in the same way
on the floor within the parent's footprint; an item whose only place is the floor (an ``anchor: floor``
child, a loose item with no top here) is a free instance on the floor. One centre furniture is fixed at
the origin.
Positions stay inside the room with every band and everything carried (in a room of its own outline, inside
its bounding box, and on its floor by the outline's placement rule, random starts and moves that keep off its
notches: ``inside_floor``). A character's head has a
variable only where a constraint reads it (a gaze); elsewhere it looks ahead (head yaw 0).

Colliders. Every pair of instances in a keyframe collides, held items included, except a child and its direct
parent (or the tops it may rest on), a worn item and what its wearer is exempt from, and items of a category
that ``stacks`` piled in one hand: two plates on a table, three onions in a pot, three glasses on a tray and a
held plate against a guest are kept apart; an item that may lie on an item's top or elsewhere (food on a plate
or beside it) is exempt from that item only where it lies on it. What rests on the floor is not exempt from
what it is under or by (a bag under a table and the table's legs), and an item that may rest on the floor is
exempt from a top's owner only in the bands it would meet resting on that top.

Passages. Two fixtures (furniture with no seat) either touch or leave a walker's width between them: after each
stage's colliders come passage pairs, the two whole footprints on the floor, whose term is
:func:`solver.colliders.passage_cost` of their gap against the spec's ``walking: passage``
(:meth:`dsl.spec.Spec.passage_width`), weighted and met like a collision; ``find_collisions`` leaves them out.

Pinned instances (real ones measured in a room, section 7.4; the player's character, section 7.3) have
no parameters: ``Problem(compiled, pinned=...)`` gives their pose per keyframe and the decoder writes it
as given (``z`` included), so they stay exactly where they were measured or put; what is attached to
them (an item in a real person's hand) is placed from that pose. A pinned instance anchors the room's
frame, so with any pin no centre furniture is fixed.

Incremental evaluation. A move changes one variable, and only some pose columns of some rows: a head
turn only the head column of its own rows; a body turn the yaw, and the places of what hangs on it.
:meth:`Problem.local` knows which columns each constraint and collider reads (from the expression:
``dist(u.position, v.position)`` reads no yaw; a circle band on its owner's centre ignores the yaw) and
keeps, per variable and kind of move, only the terms that can change and a decoder of only the rows
that change (:meth:`Problem.decode_move`); :meth:`Problem.local_term_costs` evaluates those terms with
the same group costs (Eq. 6, Eq. 7) and penetrations as :meth:`Problem.term_costs`, so the solvers'
cost differences are exact and cheap.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field, replace

import numpy as np

from constraints.analysis import dependencies
from constraints.compiler import CompiledConstraints, ConstraintGroup
from dsl import ast
from dsl.spec import FLOOR_ANCHORS, INSIDE_OUTLINE, LIE, Category
from snippet.state import HEAD, YAW, X, Y, Z
from solver.colliders import CIRCLE, BandPairs, band_rows, footprint_row

COLLISION_WEIGHT = 10.0  # cost per metre of penetration: one 10 cm overlap weighs one unmet constraint
HEAD_LIMIT = np.pi / 2  # a head turns at most 90 degrees from the body
STAGE_2D, STAGE_3D = "2d", "3d"
# what "satisfied" means for a template without a `tolerance` of its own (Template.cost_tolerance): a
# position within 1 cm of its target distance (Eq. 6 cost <= 0.01), an orientation within 15 degrees
# (Eq. 7 cost <= (1 - cos 15°) / 2); a collision is 1 cm of overlap
TOLERANCE = {"position": 0.01, "orientation": float((1 - np.cos(np.radians(15))) / 2)}  # the defaults
COLLISION_TOLERANCE = 0.01
SEEK = 0.8  # the met-seeking polish aims each term at this share of its tolerance (Problem.polish)

# pose columns as bits: what a move changes, what a term reads
_BIT = {c: 1 << c for c in (X, Y, Z, YAW, HEAD)}
XY = _BIT[X] | _BIT[Y]
XYZ = XY | _BIT[Z]
ALL = XYZ | _BIT[YAW] | _BIT[HEAD]
# a position move shifts x and y (within one surface, for an item); "all" is a jump between surfaces
# or a compound move; "group" moves a furniture and the characters at it (Problem.group)
MOVE_COLUMNS = {"position": XY, "yaw": _BIT[YAW], "head": _BIT[HEAD], "all": ALL, "group": ALL}


def _unmet_share(costs: np.ndarray, tolerance) -> np.ndarray:
    """How unmet each cost is, for the met-seeking polish: 0 up to ``SEEK`` of its tolerance, rising
    linearly to 1 at the tolerance, 1 beyond.

    >>> _unmet_share(np.array([0.0, 0.8, 0.9, 1.0, 5.0]), 1.0).round(2).tolist()
    [0.0, 0.0, 0.5, 1.0, 1.0]
    """
    tolerance = np.asarray(tolerance, dtype=float)
    return np.clip((costs - SEEK * tolerance) / ((1.0 - SEEK) * tolerance), 0.0, 1.0)


@dataclass
class Variable:
    """One pose variable: an instance over a run of keyframes."""

    instance: int
    frames: list[int]
    kind: str  # "free" | "attached" | "surface" | "fixed" | "pinned"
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

    def __init__(self, compiled: CompiledConstraints, *, collision_weight: float = COLLISION_WEIGHT,
                 prune: bool = True, pinned: dict[tuple[int, str], tuple[float, ...]] | None = None,
                 fixed_pairs: bool = True):
        """``pinned``: ``(keyframe, instance id) -> (x, y, z, yaw, head)``, poses that stay as given. Without
        ``fixed_pairs`` the colliders of two pinned instances are left out: no move changes them (the groups
        placed before the one being solved, :mod:`solver.decompose`, need only be kept clear of)."""
        self.compiled = compiled
        self.collision_weight = collision_weight
        self.fixed_pairs = fixed_pairs
        self.prune = prune  # leave out band pairs that can never meet (see _build_colliders)
        spec = compiled.spec
        self.n_frames = F = compiled.n_frames
        self.n_instances = N = len(compiled.instances)
        # the room's bounding box (the rectangle itself, or the box round an outline): its half sizes and its
        # centre; an outline's notches are kept clear by its placement rule and by proposals (inside_floor)
        x0, y0, x1, y1 = spec.room.bounds
        self.room = ((x1 - x0) / 2, (y1 - y0) / 2)
        self.room_centre = ((x0 + x1) / 2, (y0 + y1) / 2)
        self._floor_outline = np.asarray(spec.room.outline(), dtype=float) if spec.room.shaped else None
        cats = compiled.categories
        present = compiled.present
        attach = {(a.frame, a.child): a for a in compiled.attachments}
        self._attach = attach
        index = {node_id: i for i, node_id in enumerate(compiled.instances)}
        self.index = index
        self.pinned: dict[tuple[int, int], tuple[float, ...]] = {}
        for (k, node_id), pose in (pinned or {}).items():
            if node_id not in index or not 0 <= k < F or not present[k, index[node_id]]:
                raise ValueError(f"pinned {node_id!r} in keyframe {k} is not an instance of that keyframe")
            self.pinned[(k, index[node_id])] = tuple(float(x) for x in pose)

        # instances a constraint places in the room itself (a shelf with its back to a wall): they may stand
        # as close to a wall as their footprint lets them, and the room, not a centre, anchors the frame
        self.walled = np.zeros(N, dtype=bool)
        for group in compiled.groups:  # (the rule that keeps all inside an outline places nothing against a wall)
            if group.template.edge == INSIDE_OUTLINE:
                continue
            if dependencies(group.expression, group.u_category, group.v_category).names_room:
                self.walled[group.u_index] = True
        # the centre furniture: the first instance of the spec's centre category, else the first furniture
        # that no constraint places in the room (the walls hold such pieces in place)
        centre = None
        for i, c in enumerate(cats):
            if not self.pinned and c.kind == "furniture" and (c.name == spec.center if spec.center is not None
                                                              else not self.walled[i]):
                centre = i
                break
        self.centre = centre
        self.walls = spec.room.walls()
        # the walls as arrays, once: wall moves read them at every proposal
        self._wall_segments = np.asarray(self.walls.segments, dtype=float).reshape(-1, 2, 2)  # (S, 2, 2)
        self._wall_normals = np.asarray(self.walls.normals, dtype=float).reshape(-1, 2)  # out of the room
        self._wall_lengths = np.hypot(*(self._wall_segments[:, 1] - self._wall_segments[:, 0]).T)

        # top surfaces of furniture instances: rows (instance, centre x, centre y, half x, half y, height); after
        # them the floor under each furniture instance (anchor: under) and the room's floor (instance -1: no
        # parent; a floor item's centre ranges over the room shrunk by its footprint, so all of it is inside)
        surfaces: list[tuple] = []
        surface_rows: dict[int, list[int]] = {}
        self._top_rows: dict[tuple[int, str], int] = {}  # (instance, top name) -> its row
        self._top_shapes: dict[int, object] = {}  # a top's row -> its footprint (a round top is not its box)
        for i, c in enumerate(cats):
            for name, top in c.tops.items():
                surface_rows.setdefault(i, []).append(len(surfaces))
                self._top_rows[(i, name)] = len(surfaces)
                self._top_shapes[len(surfaces)] = top.footprint
                surfaces.append((i, *_box(top.footprint), top.height))
        self._floor_rows_from = len(surfaces)  # rows before this are tops (see on_floor)
        under_rows: dict[int, int] = {}
        for i, c in enumerate(cats):
            if c.kind == "furniture":
                under_rows[i] = len(surfaces)
                surfaces.append((i, *_box(c.footprint), 0.0))
        self.floor_row = len(surfaces)
        surfaces.append((-1, *self.room_centre, self.room[0], self.room[1], 0.0))
        self.surfaces = np.asarray(surfaces, dtype=float).reshape(-1, 6)

        places = self._resting_places(surface_rows)

        interactions = [[set() for _ in range(N)] for _ in range(F)]
        for k, frame in enumerate(compiled.keyframes):
            for u, v, category in frame.interactions():
                interactions[k][index[u]].add(("out", category, v))
                interactions[k][index[v]].add(("in", category, u))

        def classify(k: int, i: int):
            a = attach.get((k, compiled.instances[i]))
            if (k, i) in self.pinned:
                return ("pinned", self.pinned[(k, i)])
            if i == centre:
                return ("fixed",)
            if a is not None:
                parent = index[a.parent]
                if a.anchor == "floor":  # anywhere on the room's floor, as a free item: the parent only owns the link
                    return ("free",)
                if a.anchor == "under":  # on the floor within the parent's footprint
                    return ("surface", ((parent, under_rows[parent]),))
                if a.anchor == "top" and (a.free or cats[parent].kind == "item"):
                    # free on the parent's top, or on an item's (a tray's: a fixed point would stack its glasses)
                    return ("surface", places[(k, i)])
                return ("attached", parent, a.anchor)
            if cats[i].kind == "item":
                rows = places.get((k, i), ())
                if rows and spec.floor_for(cats[i]):  # rules.surfaces names the floor: one more place it may rest
                    rows += ((-1, self.floor_row),)
                if rows:
                    return ("surface", rows)
            # on the floor, where nothing else is allowed (or the venue has nowhere else for it in this keyframe):
            # a free item, placed in metres and colliding in both stages as anything on the floor does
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
                # furniture keeps one variable; so does, without fixed pairs, a pinned instance while its pose stays
                # (its pairs with a moving instance's variable are then one term, not one per keyframe)
                key = klass if cats[i].kind == "furniture" or (klass[0] == "pinned" and not fixed_pairs) else \
                    (klass, frozenset(interactions[k][i]))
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
        cx, cy = self.room_centre

        def add(var_index: int, role: str, lo: float, hi: float):
            variables[var_index].params[role] = len(dims)
            dims.append(Dim(lo, hi, role, var_index))

        gaze, turned = self._reading_rows(HEAD), self._reading_rows(YAW)
        for vi, var in enumerate(variables):
            if var.kind == "free":  # inside the room with every band and everything it carries
                radius = min(max(self._reach(k, var.instance) for k in var.frames), hx, hy)
                if self.walled[var.instance]:  # its own constraints keep the rest inside (overhang of room)
                    radius = min(radius, _inscribed(cats[var.instance]))
                add(vi, "x", cx - hx + radius, cx + hx - radius)
                add(vi, "y", cy - hy + radius, cy + hy - radius)
            if var.kind == "surface":
                if len(var.candidates) > 1:
                    add(vi, "surface", 0.0, len(var.candidates) - 1e-9)
                add(vi, "sx", -1.0, 1.0)
                add(vi, "sy", -1.0, 1.0)
            # an item on a top that no constraint turns lies square to it, the way it fits best (_fit_yaw); a
            # character lying on a bed lies along it, the way its place to lie says (no turn of its own)
            square = var.kind == "surface" and not turned[var.frames, var.instance].any()
            if var.kind not in ("fixed", "pinned") and not square and not self._lies(var):
                add(vi, "yaw", -np.pi, np.pi)
            if var.kind not in ("fixed", "pinned"):
                if var.character and gaze[var.frames, var.instance].any():
                    add(vi, "head", -HEAD_LIMIT, HEAD_LIMIT)
        self.dims = dims
        self.lower = np.array([d.lo for d in dims])
        self.upper = np.array([d.hi for d in dims])
        self.circular = np.array([d.role == "yaw" for d in dims], dtype=bool)
        self._build_decoder()
        self._build_colliders()
        self._build_groups()

    def _resting_places(self, surface_rows: dict[int, list[int]]) -> dict[tuple[int, int], tuple[tuple[int, int], ...]]:
        """``(keyframe, instance) -> ((parent, surface row), ...)``: the tops an item may rest on there, for the
        items that rest on a top of their own choosing: a free child of an ``anchor: top`` link (on the top its link
        names, else on any of the parent's), the child of an item's top (a glass on a tray), and an item nobody
        holds (on the tops of what ``rules.surfaces`` allows it that are in the keyframe, furniture's and items').

        Two limits keep every choice possible: an item never rests on what rests on it, however far down (a loose
        item is offered an item's top only where that item does not, through links and the places offered before
        it, rest on it; items in instance order); and a top with a ``capacity`` is offered to no more items than it
        has room for after the children its links put there (to the free children first, then to the loose items,
        in instance order), so that no choice can overfill it; a top with a ``headroom`` is offered to no item
        taller than that, and a top to no item whose footprint fits it at no turn (:meth:`_room_for`). An item
        that these leave with no top keeps its tops (and ``snippet check`` reports the overfilled one, the item too
        tall for it or the overhang)."""
        compiled, spec, cats = self.compiled, self.compiled.spec, self.compiled.categories
        out: dict[tuple[int, int], tuple[tuple[int, int], ...]] = {}
        capacity = {row: top.capacity for (i, name), row in self._top_rows.items()
                    if (top := cats[i].tops[name]).capacity is not None}
        headroom = {row: top.headroom for (i, name), row in self._top_rows.items()
                    if (top := cats[i].tops[name]).headroom is not None}
        allowed: dict[str, set[str]] = {}  # item category -> the categories whose tops it may rest on
        tops: dict[tuple[str, str], list[str]] = {}  # (item category, holder category) -> those tops' names
        for k in range(self.n_frames):
            here = [j for j in range(self.n_instances) if compiled.present[k, j]]
            links = {self.index[child]: a for (frame, child), a in self._attach.items() if frame == k}
            rests_on: dict[int, set[int]] = {i: {self.index[a.parent]} for i, a in links.items()}
            room = dict(capacity)
            for a in links.values():  # what the links put on a top they name (or mean): taken first
                if a.anchor == "top" and a.top is not None:
                    row = self._top_rows[(self.index[a.parent], a.top)]
                    if row in room:
                        room[row] -= 1
            for i, a in sorted(links.items()):
                parent = self.index[a.parent]
                if a.anchor != "top" or not (a.free or cats[parent].kind == "item"):
                    continue
                if a.top is not None:
                    out[(k, i)] = ((parent, self._top_rows[(parent, a.top)]),)
                else:
                    out[(k, i)] = _offer(self._room_for(i, [(parent, r) for r in surface_rows.get(parent, [])],
                                                        headroom), room)
            for i in here:
                if cats[i].kind != "item" or i in links:
                    continue
                if cats[i].name not in allowed:
                    allowed[cats[i].name] = set(spec.surfaces_for(cats[i]))
                rows = []
                for j in here:
                    if j == i or cats[j].name not in allowed[cats[i].name]:
                        continue
                    if cats[j].kind == "item":
                        if _reaches(rests_on, j, i):  # it rests on this item: this item cannot rest on it
                            continue
                        rests_on.setdefault(i, set()).add(j)
                    key = (cats[i].name, cats[j].name)
                    if key not in tops:
                        tops[key] = spec.tops_for(cats[i], cats[j])
                    rows += [(j, self._top_rows[(j, name)]) for name in tops[key]]
                if rows:
                    out[(k, i)] = _offer(self._room_for(i, rows, headroom), room)
        return out

    def _lies(self, var: Variable) -> bool:
        """Whether a variable is a character lying on a bed (the child of a ``lie`` link in its frames)."""
        if var.kind != "attached":
            return False
        return self._attach[(var.frames[0], self.compiled.instances[var.instance])].anchor == LIE

    def on_floor(self, row: int) -> bool:
        """Whether surface row ``row`` is the floor (the room's, or under a furniture) rather than a top."""
        return row >= self._floor_rows_from

    def _reach(self, k: int, i: int) -> float:
        """How far from its position an instance's bands reach in keyframe k, with the bands of what hangs on
        it (a sitter, the items in its hands: a held bag must not poke through a wall either)."""
        own = self.compiled.category(k, i)  # lying on a bed: its lying body
        out = _band_reach(own)
        for (frame, child), a in self._attach.items():
            if frame != k or self.index[a.parent] != i or a.free or a.anchor in ("top", "floor", "under"):
                continue
            anchor = _anchor_of(own, a)
            offset = float(np.hypot(*anchor.offset)) if anchor is not None else 0.0
            out = max(out, offset + self._reach(k, self.index[child]))
        return out

    def _reading_rows(self, column: int) -> np.ndarray:
        """``(F, N)``: where some constraint reads a pose column of an instance. A character's head turns
        only where one reads it (a gaze: ``look at``, ``talk to``); with nothing to look at it looks ahead
        (head yaw 0). An item on a top turns only where one reads its yaw."""
        out = np.zeros((self.n_frames, self.n_instances), dtype=bool)
        for group in self.compiled.groups:
            depends = dependencies(group.expression, group.u_category, group.v_category)
            if depends.reads_u & _BIT[column]:
                out[group.frames, group.u_index] = True
            if depends.reads_v & _BIT[column]:
                out[group.v_frames, group.v_index] = True
        return out

    def _room_for(self, i: int, rows: list[tuple[int, int]], headroom: dict[int, float]) -> list[tuple[int, int]]:
        """The (parent, surface row) places that have room for instance i: its footprint fits the top at some turn
        (a 0.35 m tray does not lie on a 0.3 m deep shelf), and the top's ``headroom`` (if any) is at least its
        height; all of them where none has (the check reports where it overhangs or is too tall)."""
        category = self.compiled.categories[i]
        kept = [(p, r) for p, r in rows if self._fits(i, r)
                and (r not in headroom or category.height <= headroom[r] + 1e-9)]
        return kept or rows

    def _fits(self, i: int, row: int) -> bool:
        """Whether instance i's footprint fits surface ``row`` at some turn: within a round top's circle (its reach
        from its centre), within a box top at one of the turns :meth:`_fitting_turns` tries."""
        top = self._top_shapes.get(row)
        if top is not None and top.shape == "circle":
            return self.compiled.categories[i].footprint.bounding_radius() <= top.radius + 1e-9
        if not np.isnan(self._fitting_turns(i, row)).all():
            return True
        radius, vertices = self._extent_shapes([i])  # square to the top, or a quarter turn (a tray on a tray)
        ex, ey = _extents(np.array([[0.0], [np.pi / 2]]), radius, vertices)
        half = self.surfaces[row, 3:5]
        return bool(((ex[:, 0] <= half[0] + 1e-9) & (ey[:, 0] <= half[1] + 1e-9)).any())

    def _fitting_turns(self, i: int, row: int) -> np.ndarray:
        """``(360,)``: for each 1-degree bin of turns relative to surface ``row`` (from -180), the nearest
        turn at which instance i's footprint fits the surface's box; nan where none does (cached)."""
        cache = self.__dict__.setdefault("_turn_tables", {})
        key = (self.compiled.categories[i].name, row)
        if key not in cache:
            angles = np.radians(np.arange(360) - 179.5)
            radius, vertices = self._extent_shapes([i])
            ex, ey = _extents(angles[:, None], radius, vertices)
            fits = (ex[:, 0] <= self.surfaces[row, 3] + 1e-12) & (ey[:, 0] <= self.surfaces[row, 4] + 1e-12)
            table = np.full(360, np.nan)
            if fits.any():
                good = np.flatnonzero(fits)
                gap = np.abs(np.arange(360)[:, None] - good[None, :])
                table = angles[good[np.argmin(np.minimum(gap, 360 - gap), axis=1)]]
            cache[key] = table
        return cache[key]

    def _fit_yaw(self, i: int, row: int) -> float:
        """The turn relative to surface ``row`` (0 or a quarter turn) at which instance i's footprint fits
        its box best."""
        radius, vertices = self._extent_shapes([i])
        half = self.surfaces[row, 3:5]
        fits = []
        for yaw in (0.0, np.pi / 2):
            ex, ey = _extents(np.array([[yaw]]), radius, vertices)
            fits.append(max(float(ex[0, 0]) - half[0], float(ey[0, 0]) - half[1]))
        return 0.0 if fits[0] <= fits[1] + 1e-12 else float(np.pi / 2)

    # -- decoding ------------------------------------------------------------------------------------------

    @property
    def dim(self) -> int:
        return len(self.dims)

    def _build_decoder(self):
        """Record how every pose row is made from the parameters, then build the full decoder.

        Direct entries copy a parameter into a column; derived rows (a sitter at its chair's seat, an
        item on a table top) are placed from their parents' rows, level by level. The same records
        give the restricted decoders of single moves (:meth:`local`).
        """
        cats = self.compiled.categories
        direct = []  # (column, keyframe, instance, parameter)
        for var in self.variables:
            for role, column in (("x", X), ("y", Y), ("yaw", YAW), ("head", HEAD)):
                if role in var.params:
                    direct.extend((column, k, var.instance, var.params[role]) for k in var.frames)
        self._direct_array = np.array(direct, dtype=np.intp).reshape(-1, 4)

        # derived placements, in dependency levels (parents before children)
        depth = np.zeros((self.n_frames, self.n_instances), dtype=int)
        for k in range(self.n_frames):
            for i in range(self.n_instances):
                depth[k, i] = self._depth(k, i, set())
        rigid_levels: dict[int, list] = {}
        surface_levels: dict[int, list] = {}
        self._parents: dict[tuple[int, int], tuple[int, ...]] = {}  # (keyframe, child) -> parent instances
        for var in self.variables:
            for k in var.frames:
                level = depth[k, var.instance]
                if var.kind == "attached":
                    a = self._attach[(k, self.compiled.instances[var.instance])]
                    parent = self.index[a.parent]
                    holder = self.compiled.category(k, parent)  # a lying holder's hands are where they lie
                    anchor = _anchor_of(holder, a)
                    if a.anchor == "top":  # the top it names, else the first (a free child is a surface variable)
                        row = self.surfaces[self._top_rows[(parent, a.top or next(iter(cats[parent].tops)))]]
                        offset, height = (row[1], row[2]), row[5]
                    elif anchor is None:
                        # at the parent's position: on top of an item (soup in a dish), at a wearer's base
                        offset, height = (0.0, 0.0), cats[parent].height if cats[parent].kind == "item" else 0.0
                    else:
                        offset, height = anchor.offset, anchor.height
                    if a.anchor == "seat":
                        height = 0.0  # a sitter's own frame stays on the floor; its bands start there
                    entry = (k, var.instance, parent, offset[0], offset[1], height)
                    if a.anchor == LIE:  # it lies along the bed at the mattress, facing its foot end
                        entry += (anchor.turn,)
                    rigid_levels.setdefault(level, []).append(entry)
                    self._parents[(k, var.instance)] = (parent,)
                elif var.kind == "surface":
                    surface_levels.setdefault(level, []).append((k, var.instance, var))
                    self._parents[(k, var.instance)] = tuple(sorted({p for p, _ in var.candidates if p >= 0}))
        self._level_entries = [(rigid_levels.get(level, []), surface_levels.get(level, []))
                               for level in sorted(set(rigid_levels) | set(surface_levels))]
        self._children: dict[tuple[int, int], list[int]] = {}
        for (k, child), parents in self._parents.items():
            for parent in parents:
                self._children.setdefault((k, parent), []).append(child)
        self._decoder = self._make_decoder(np.ones((self.n_frames, self.n_instances), dtype=bool))
        # what every decoding starts from: zeros, and the pinned rows as given
        self._base = np.zeros((self.n_frames, self.n_instances, 5))
        for (k, i), pose in self.pinned.items():
            self._base[k, i, [X, Y, Z, YAW, HEAD]] = pose

        # the heights an instance's base can take (items may jump between surfaces of different heights)
        self._heights: dict[tuple[int, int], set[float]] = {key: {pose[Z]} for key, pose in self.pinned.items()}
        for rigid, surface in self._level_entries:
            for k, child, parent, _, _, h, *_ in rigid:
                self._heights[(k, child)] = {z + h for z in self._heights.get((k, parent), {0.0})}
            for k, child, var in surface:
                self._heights[(k, child)] = {z + self.surfaces[row, 5] for parent, row in var.candidates
                                             for z in self._heights.get((k, parent), {0.0})}

    def _make_decoder(self, keep: np.ndarray, head_only: bool = False) -> _Decoder:
        """A decoder of the rows where ``keep`` ``(F, N)`` is true; with ``head_only``, of their head columns
        only (a head turn changes nothing else, and nothing is placed from a head)."""
        direct = self._direct_array
        direct = direct[keep[direct[:, 1], direct[:, 2]] & ((direct[:, 0] == HEAD) | (not head_only))]
        direct_arrays = tuple(direct[:, m].copy() for m in range(4))
        levels = []
        for rigid_entries, surface_entries in () if head_only else self._level_entries:
            kept = [e for e in rigid_entries if keep[e[0], e[1]]]
            rigid = np.array([e[:6] for e in kept], dtype=float).reshape(-1, 6)
            entries = [e for e in surface_entries if keep[e[0], e[1]]]
            if not len(rigid) and not entries:
                continue
            rigid_arrays = None
            if len(rigid):
                # a lying character's yaw is its bed's plus the place's turn (nan: a child that keeps its own)
                turns = np.array([e[6] if len(e) > 6 else np.nan for e in kept]) if any(len(e) > 6 for e in kept) \
                    else None
                rigid_arrays = (rigid[:, 0].astype(np.intp), rigid[:, 1].astype(np.intp), rigid[:, 2].astype(np.intp),
                                rigid[:, 3], rigid[:, 4], rigid[:, 5], turns)
            surface_arrays = None
            if entries:
                width = max(len(v.candidates) for _, _, v in entries)
                cand_parent = np.zeros((len(entries), width), dtype=np.intp)
                cand_row = np.zeros((len(entries), width), dtype=np.intp)
                cand_fit = np.zeros((len(entries), width))  # the turn of an item with no yaw of its own
                cand_turns = np.zeros((len(entries), width, 360))  # where a turn does not fit: the nearest that does
                for e, (_, i, var) in enumerate(entries):
                    for c in range(width):
                        parent, row = var.candidates[min(c, len(var.candidates) - 1)]
                        cand_parent[e, c], cand_row[e, c] = parent, row
                        cand_fit[e, c] = self._fit_yaw(i, row)
                        cand_turns[e, c] = self._fitting_turns(i, row)
                surface_param = np.array([v.params.get("surface", -1) for _, _, v in entries], dtype=np.intp)
                radius, vertices = self._extent_shapes([i for _, i, _ in entries])
                surface_arrays = (np.array([k for k, _, _ in entries], dtype=np.intp),
                                  np.array([i for _, i, _ in entries], dtype=np.intp),
                                  surface_param, surface_param >= 0,
                                  np.array([v.params["sx"] for _, _, v in entries], dtype=np.intp),
                                  np.array([v.params["sy"] for _, _, v in entries], dtype=np.intp),
                                  np.array([len(v.candidates) for _, _, v in entries], dtype=np.intp),
                                  cand_parent, cand_row, np.arange(len(entries)),
                                  np.array([v.params.get("yaw", -1) for _, _, v in entries], dtype=np.intp), radius,
                                  vertices, cand_fit, cand_turns)
            levels.append((rigid_arrays, surface_arrays))
        return _Decoder(direct_arrays if len(direct) else None, levels)

    def _extent_shapes(self, instances) -> tuple[np.ndarray, np.ndarray]:
        """The footprints of items that rest on surfaces, for :func:`_extents`: a reach around the position
        that turns with nothing (a circle's radius plus its offset, 0 for a polygon) ``(E,)`` and polygon
        vertices ``(E, K, 2)`` (a circle has none; shorter lists repeat their first vertex)."""
        radius, polygons = [], []
        for i in instances:
            fp = self.compiled.categories[i].footprint
            poly = fp.polygon()
            radius.append(0.0 if poly is not None else fp.radius + float(np.hypot(*fp.offset)))
            polygons.append(np.asarray(poly if poly is not None else [(0.0, 0.0)], dtype=float))
        width = max(len(p) for p in polygons)
        vertices = np.stack([np.concatenate([p, np.repeat(p[:1], width - len(p), axis=0)]) for p in polygons])
        return np.asarray(radius, dtype=float), vertices

    def _depth(self, k: int, i: int, seen: set) -> int:
        var_index = self.var_of[k, i]
        if var_index < 0:
            return 0
        var = self.variables[var_index]
        if var.kind == "attached":
            parent = self.index[self._attach[(k, self.compiled.instances[i])].parent]
            return 1 + self._depth(k, parent, seen | {i})
        if var.kind == "surface":  # the room's floor (parent -1) is placed by nothing
            return 1 + max((self._depth(k, p, seen | {i}) for p, _ in var.candidates if p >= 0), default=0)
        return 0

    def decode(self, params: np.ndarray) -> np.ndarray:
        """Parameter vectors ``(B, dim)`` -> state batch ``(B, F, N, 5)``."""
        params = np.atleast_2d(params)
        state = np.repeat(self._base[None], params.shape[0], axis=0)
        _apply(self._decoder, params, state, self.surfaces)
        return state

    def decode_move(self, params: np.ndarray, state: np.ndarray, vi: int, kind: str = "all") -> np.ndarray:
        """Bring ``state`` (the decoding of parameters that differ from ``params`` only in what a move of
        kind ``kind`` on variable ``vi`` changes) up to date with ``params``, in place; returns it."""
        _apply(self.local(vi, kind).decoder, params, state, self.surfaces)
        return state

    def supports(self, params: np.ndarray) -> list[dict[str, str]]:
        """What each surface-bound item rests on (a furniture, or an item: food on a plate), per keyframe, for one
        parameter vector (an item on the floor, under a furniture or not, rests on none)."""
        out = [dict() for _ in range(self.n_frames)]
        for var in self.variables:
            if var.kind != "surface":
                continue
            c = 0
            if "surface" in var.params:
                c = int(np.clip(np.floor(params[var.params["surface"]]), 0, len(var.candidates) - 1))
            parent, row = var.candidates[c]
            if self.on_floor(row):
                continue
            parent = self.compiled.instances[parent]
            for k in var.frames:
                out[k][self.compiled.instances[var.instance]] = parent
        return out

    def confine(self, around: np.ndarray, near: float) -> Problem:
        """This problem with every position kept within ``near`` metres, along each axis, of its value in
        ``around`` (a parameter vector: a coarse stage's result) and without the band pairs of a pinned instance
        that then cannot reach the other one's bands: their depth is 0 at every state the bounds allow, so the
        cost is the same there (a later group's fine stage among far neighbours, :func:`solver.pipeline.instantiate`;
        passages are all kept). The same parameters; nothing is built again but the caches of the terms."""
        out = Problem.__new__(Problem)
        out.__dict__.update({key: value for key, value in self.__dict__.items()
                             if key not in ("_local_cache", "_term_layout", "_incidence", "_reader_index",
                                            "_touched_cache")})
        around = np.asarray(around, dtype=float)
        out.lower, out.upper = self.lower.copy(), self.upper.copy()
        for d, dim in enumerate(self.dims):
            if dim.role in ("x", "y"):
                out.lower[d] = min(max(out.lower[d], around[d] - near), out.upper[d])
                out.upper[d] = max(min(out.upper[d], around[d] + near), out.lower[d])
        F, N = self.n_frames, self.n_instances
        pinned = np.zeros((F, N), dtype=bool)
        spot = np.zeros((F, N, 2))
        for (k, i), pose in self.pinned.items():
            pinned[k, i], spot[k, i] = True, pose[:2]
        # the box each moving position keeps in, and how far beyond it what places it may put it
        box = np.tile(np.array([-np.inf, -np.inf, np.inf, np.inf]), (F, N, 1))
        extra = np.zeros((F, N))
        for k, i in zip(*np.nonzero(self.compiled.present & ~pinned), strict=True):
            found = self._box(int(k), int(i), around, near)
            if found is not None:
                box[k, i], extra[k, i] = found
        keep = np.ones(len(self.band_pairs), dtype=bool)
        for part in self.band_pairs.parts:
            if part.width is not None:
                continue
            f, a, b = part.frames, part.a, part.b
            pa, pb = pinned[f, a], pinned[f, b]
            fixed, moving = np.where(pa, a, b), np.where(pa, b, a)
            p, q = spot[f, fixed], box[f, moving]
            gap = np.hypot(np.maximum(np.maximum(q[:, 0] - p[:, 0], p[:, 0] - q[:, 2]), 0.0),
                           np.maximum(np.maximum(q[:, 1] - p[:, 1], p[:, 1] - q[:, 3]), 0.0))
            reach = sum(np.hypot(shape[:, 1], shape[:, 2]) + np.where(shape[:, 0] == CIRCLE, shape[:, 3],
                                                                      np.hypot(shape[:, 3], shape[:, 4]))
                        for shape in (part.shape_a, part.shape_b))
            keep[part.order] = ~((pa != pb) & (gap > reach + extra[f, moving] + 1e-6))
        out.band_pairs = self.band_pairs.select(keep)
        renumber = np.cumsum(keep) - 1  # the kept pairs' places in the new order
        for part in out.band_pairs.parts:
            part.order = renumber[part.order]
        out._band_reads = tuple(column[keep] for column in self._band_reads)
        return out

    def _box(self, k: int, i: int, around: np.ndarray, near: float):
        """The box (x0, y0, x1, y1) that instance i's position keeps in, in keyframe k, where each position keeps
        within ``near`` of ``around``, and how far beyond it what places it may put it (a sitter at its chair's
        seat, an item on a top: each parent's reach and 0.5 m); None where that is not known (an item that may
        rest on several parents, or on the floor)."""
        extra = 0.0
        while True:
            var = self.variables[self.var_of[k, i]]
            if var.kind == "free" and "x" in var.params:
                x, y = around[var.params["x"]], around[var.params["y"]]
                return (x - near, y - near, x + near, y + near), extra
            if var.kind in ("fixed", "pinned"):
                x, y = self.pinned.get((k, i), (0.0, 0.0))[:2]
                return (x, y, x, y), extra
            parents = self._parents.get((k, i), ())
            if var.kind not in ("attached", "surface") or len(parents) != 1:
                return None
            i = parents[0]
            extra += _band_reach(self.compiled.category(k, i)) + 0.5

    # -- colliders -----------------------------------------------------------------------------------------

    def _exempt(self, k: int, i: int, j: int) -> bool:
        """Whether two instances never collide in keyframe k: a child and its direct parent (a sitter and
        its seat, a holder and what it holds, an item and what it rests on or in, a loose item and the
        surfaces it may rest on; not a character lying on a bed and the bed: it lies on the mattress, which it
        only touches, and clear of a headboard); an item worn at its wearer's position and whatever the wearer is exempt
        from; two items of one category that ``stacks`` on one parent (a pile of menus); two items on or in
        one parent whose top ``shares`` (ingredients mixing in a bowl). Anything else
        collides: two plates on one table, a held plate and a seated guest, three onions in one pot. What rests
        on the floor is exempt from nothing: a bag under a table keeps clear of its legs (the top, above it,
        never meets it), one that may rest on a table or on the floor is exempt from the table only where it
        would meet it resting on its top (:meth:`_rest_heights`)."""
        if j in self._supports_of(k, i) or i in self._supports_of(k, j):
            return True
        for child, other in ((i, j), (j, i)):
            wearer = self._wearer_of(k, child)
            if wearer is not None and wearer != other and self._exempt(k, wearer, other):
                return True
        cats = self.compiled.categories
        a, b = self._attach.get((k, self.compiled.instances[i])), self._attach.get((k, self.compiled.instances[j]))
        if (a is not None and b is not None and a.parent == b.parent and a.anchor == b.anchor == "top"
                and (a.top == b.top or None in (a.top, b.top))
                and all(cats[self.index[a.parent]].tops[x.top].shares if x.top else cats[self.index[a.parent]].shares
                        for x in (a, b))):  # mixing in one bowl
            return True
        if cats[i] is cats[j] and cats[i].stacks:  # piled in one hand
            return (a is not None and b is not None and a.anchor == b.anchor == "hand" and a.parent == b.parent
                    and a.hand == b.hand)
        return False

    def _supports_of(self, k: int, i: int) -> set[int]:
        """:meth:`_supports`, worked out once per instance and keyframe (a large snippet's colliders ask per pair)."""
        memo = self.__dict__.setdefault("_supports_memo", {})
        out = memo.get((k, i))
        if out is None:
            out = memo[k, i] = self._supports(k, i)
        return out

    def _wearer_of(self, k: int, i: int) -> int | None:
        """:meth:`_wearer`, worked out once per instance and keyframe."""
        memo = self.__dict__.setdefault("_wearer_memo", {})
        if (k, i) not in memo:
            memo[k, i] = self._wearer(k, i)
        return memo[k, i]

    def _supports(self, k: int, i: int) -> set[int]:
        """What an instance hangs on or rests on in keyframe k: its attachment's parent (pinned or not), or
        the furniture a surface-bound item may rest on. Not the parent of a ``floor``, ``under`` or ``lie`` link, nor
        the tops an item that may also rest on the floor may rest on (see :meth:`_rest_heights`)."""
        out = set()
        a = self._attach.get((k, self.compiled.instances[i]))
        if a is not None and a.anchor not in FLOOR_ANCHORS and a.anchor != LIE:
            out.add(self.index[a.parent])
        var = self.variables[self.var_of[k, i]]
        if var.kind == "surface" and not any(self.on_floor(r) for _, r in var.candidates):
            # an item it may lie beside is not one (:meth:`_choice_rests`: food beside a plate on the table)
            out.update(p for p, _ in var.candidates if not self._choice_rests(k, i, p))
        return out

    def _choice_rests(self, k: int, i: int, j: int) -> list[float]:
        """The heights above item j's base at which item i, which may rest on j's tops or elsewhere in keyframe k,
        rests on j: their band pairs collide except where i's base is at one of them (food on the plate, not beside
        it on the table). Empty where j is not an item, or i rests on j alone."""
        var = self.variables[self.var_of[k, i]]
        if var.kind != "surface" or self.compiled.categories[j].kind != "item" or \
                len({p for p, _ in var.candidates}) < 2:
            return []
        return [float(self.surfaces[r, 5]) for p, r in var.candidates if p == j]

    def _rest_heights(self, k: int, i: int, j: int) -> list[float]:
        """The heights above j's base at which item i may rest on one of j's tops in keyframe k, where i may
        also rest on the floor: its band pairs with j that meet at one of these heights are exempt (a pot's
        walls around what lies in it), the others collide (a bag on the floor against a desk's body)."""
        var = self.variables[self.var_of[k, i]]
        if var.kind != "surface" or not any(self.on_floor(r) for _, r in var.candidates) or self._choice_rests(k, i, j):
            return []
        return [float(self.surfaces[r, 5]) for p, r in var.candidates if p == j and not self.on_floor(r)]

    def _wearer(self, k: int, i: int) -> int | None:
        """The character an item is worn by (attached at its position) in keyframe k, if any."""
        a = self._attach.get((k, self.compiled.instances[i]))
        if a is None or a.anchor != "position" or not self.compiled.categories[self.index[a.parent]].is_character:
            return None
        return self.index[a.parent]

    def _build_colliders(self):
        """Collider pairs of both stages. A 3D band pair whose height ranges cannot overlap at any base
        height the two instances can take (a seat under a table top) is left out: it is always zero; one
        whose ranges always overlap skips the height comparison."""
        cats = self.compiled.categories
        floor: list[tuple[int, int, int]] = []
        # the 3D band pairs: keyframe, instances, each side's band (its row in `table`), whether their heights are
        # compared; and where a run of them rests on the other's top at some heights, ``(first, count, heights)``
        frames_of, a_of, b_of, bands_a, bands_b, check, lying_at = [], [], [], [], [], [], []
        seen: set = set()
        table: list[tuple] = []  # every band row once
        shapes: dict[int, list[int]] = {}
        # the band pairs two instances make, by what decides them (their categories, base heights and rests): a
        # large snippet's many pairs of a walker and an earlier group's chairs share a few of these
        made: dict[tuple, tuple[list[int], list[int], list[bool]]] = {}

        def rows_of(category) -> list[int]:  # each category's band rows once: a large snippet asks for them per pair
            if id(category) not in shapes:
                rows = band_rows(category)
                shapes[id(category)] = list(range(len(table), len(table) + len(rows)))
                table.extend(rows)
            return shapes[id(category)]

        def bands_of(cat_i, cat_j, zi, zj, rests_i, rests_j) -> tuple[list[int], list[int], list[bool]]:
            """Each band pair kept: i's band, j's band (their rows in ``table``) and whether their heights are
            compared."""
            out: tuple[list[int], list[int], list[bool]] = ([], [], [])
            for x in rows_of(cat_i):  # a lying character: its lying body
                ra = table[x]
                for y in rows_of(cat_j):
                    rb = table[y]
                    if (any(_overlap(h + ra[5], h + ra[6], rb[5], rb[6]) for h in rests_i)
                            or any(_overlap(ra[5], ra[6], h + rb[5], h + rb[6]) for h in rests_j)):
                        continue  # what meets where one rests on the other's top
                    meet = [min(a + ra[6], b + rb[6]) - max(a + ra[5], b + rb[5]) > 1e-9 for a in zi for b in zj]
                    if self.prune and not any(meet):
                        continue
                    out[0].append(x)
                    out[1].append(y)
                    out[2].append(not (self.prune and all(meet)))
            return out
        for k in range(self.n_frames):
            ids = [i for i in range(self.n_instances) if self.compiled.present[k, i]]
            signature_of = {i: self._signature(k, i) for i in ids}  # (asked for once per instance, not per pair)
            # without fixed pairs, a pinned instance pairs only with the instances that move (a later group of a
            # large snippet has every earlier one pinned: their pairs among themselves are most of all pairs)
            held = set() if self.fixed_pairs else {i for i in ids if (k, i) in self.pinned}
            free = [i for i in ids if i not in held]
            for x, i in enumerate(ids):
                for j in free[bisect.bisect_right(free, i):] if i in held else ids[x + 1:]:
                    signature = (signature_of[i], signature_of[j])
                    if signature in seen:  # the same variables in an earlier keyframe: counted once, in both stages
                        continue
                    if self._exempt(k, i, j):  # (after the look-up: a pair seen before was not exempt)
                        continue
                    vi, vj = self.variables[self.var_of[k, i]], self.variables[self.var_of[k, j]]
                    seen.add(signature)
                    # 2D: only placed roots (characters, furniture, loose items); items on surfaces are skipped
                    if self._placed_root(vi) and self._placed_root(vj):
                        floor.append((k, i, j))
                    # 3D: every band pair, held items' too
                    zi, zj = self._heights.get((k, i), {0.0}), self._heights.get((k, j), {0.0})
                    rests_i, rests_j = self._rest_heights(k, i, j), self._rest_heights(k, j, i)
                    # i's base above j's where one lies on the other's top, and may lie elsewhere
                    lying = [*self._choice_rests(k, i, j), *(-h for h in self._choice_rests(k, j, i))]
                    cat_i, cat_j = self.compiled.category(k, i), self.compiled.category(k, j)
                    key = (id(cat_i), id(cat_j), frozenset(zi), frozenset(zj), tuple(rests_i), tuple(rests_j))
                    kept = made.get(key)
                    if kept is None:
                        kept = made[key] = bands_of(cat_i, cat_j, zi, zj, rests_i, rests_j)
                    n = len(kept[0])
                    if lying and n:
                        lying_at.append((len(frames_of), n, lying))
                    frames_of.extend([k] * n)
                    a_of.extend([i] * n)
                    b_of.extend([j] * n)
                    bands_a.extend(kept[0])
                    bands_b.extend(kept[1])
                    check.extend(kept[2])
        # passages, after the colliders in both stages: two fixtures' whole footprints on the floor
        passages = self._passages()
        walk = self.compiled.spec.passage_width()
        # 2D: footprints on the floor, whatever their heights (a desk's box, not its bounding circle: a
        # receptionist stands 0.4 m behind a 2 m desk, well inside the circle round it)
        f = np.array(floor + passages, dtype=np.intp).reshape(-1, 3)
        widths = np.r_[np.zeros(len(floor)), np.full(len(passages), walk)]
        rows = [footprint_row(c) for c in cats]
        shape_fa = np.array([rows[i] for i in f[:, 1]], dtype=float).reshape(-1, 7)
        shape_fb = np.array([rows[j] for j in f[:, 2]], dtype=float).reshape(-1, 7)
        self.floor_pairs = BandPairs(f[:, 0], f[:, 1], f[:, 2], shape_fa, shape_fb, np.zeros(len(f), dtype=bool),
                                     widths=widths)
        count = len(frames_of)
        p = np.concatenate([np.array([frames_of, a_of, b_of], dtype=np.intp).reshape(3, -1).T,
                            np.array(passages, dtype=np.intp).reshape(-1, 3)])
        bands = np.array(table, dtype=float).reshape(-1, 7)
        shape_a = np.concatenate([bands[np.array(bands_a, dtype=np.intp)],
                                  np.array([rows[i] for _, i, _ in passages], dtype=float).reshape(-1, 7)])
        shape_b = np.concatenate([bands[np.array(bands_b, dtype=np.intp)],
                                  np.array([rows[j] for _, _, j in passages], dtype=float).reshape(-1, 7)])
        rest = np.full((len(p), max((len(h) for _, _, h in lying_at), default=0) or 1), np.nan)
        for first, n, heights in lying_at:
            rest[first:first + n, :len(heights)] = heights
        self.band_pairs = BandPairs(p[:, 0], p[:, 1], p[:, 2], shape_a, shape_b,
                                    np.r_[np.array(check, dtype=bool), np.zeros(len(passages), dtype=bool)], rest,
                                    widths=np.r_[np.zeros(count), np.full(len(passages), walk)])

        # what each pair reads: positions, and the yaw unless the band is a circle on the instance's centre
        def reads(shape):
            turns = (shape[:, 0] != CIRCLE) | (shape[:, 1] != 0) | (shape[:, 2] != 0)
            return np.where(turns, XYZ | _BIT[YAW], XYZ)
        self._band_reads = (p[:, 0], p[:, 1], p[:, 2], reads(shape_a).astype(np.int64), reads(shape_b).astype(np.int64))
        self._floor_reads = (f[:, 0], f[:, 1], f[:, 2], (reads(shape_fa) & ~_BIT[Z]).astype(np.int64),
                             (reads(shape_fb) & ~_BIT[Z]).astype(np.int64))

    def _passages(self) -> list[tuple[int, int, int]]:
        """``(keyframe, i, j)``: the pairs of fixtures (furniture with no seat) whose gap is a passage term, once per
        pair of variables (a fixture keeps one through the snippet), where one of them moves and the spec has a
        passage width (:meth:`dsl.spec.Spec.passage_width`). A seat is left out: its sitter places it, at a table
        or beside another seat, and nobody walks between a chair and its table."""
        if self.compiled.spec.passage_width() <= 0:
            return []
        cats = self.compiled.categories
        fixture = [c.kind == "furniture" and c.seat is None for c in cats]
        out, seen = [], set()
        for k in range(self.n_frames):
            ids = [i for i in range(self.n_instances) if self.compiled.present[k, i] and fixture[i]]
            for x, i in enumerate(ids):
                for j in ids[x + 1:]:
                    vi, vj = self.variables[self.var_of[k, i]], self.variables[self.var_of[k, j]]
                    if not (vi.params or vj.params) or self._exempt(k, i, j):
                        continue
                    key = (self.var_of[k, i], self.var_of[k, j])
                    if key not in seen:
                        seen.add(key)
                        out.append((k, i, j))
        return out

    def _placed_root(self, var: Variable) -> bool:
        """Whether a variable takes part in the 2D stage's circle colliders: free and fixed ones, and pinned
        ones standing on the floor (a pinned item on a real table is not a floor obstacle)."""
        if var.kind == "pinned":
            return self.compiled.categories[var.instance].kind != "item"
        return var.kind in ("free", "fixed")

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
            return own + tuple(s for p, _ in var.candidates if p >= 0 for s in self._signature(k, p))
        return own

    def _build_groups(self):
        """Constraint groups as the solver evaluates them.

        Two reductions: an instance that repeats another frame's instance on the same variables is
        counted once (section 6.2.1), and groups whose closures compute the same function are merged,
        so one batched evaluation serves them all: ``dist(u.position, v.position)`` is the same for any
        u, and ``u.head`` for any two characters with the same head anchor (the ``key`` of
        :func:`constraints.analysis.dependencies`).
        """
        merged: dict[tuple, list] = {}
        reads: dict[tuple, tuple[int, int]] = {}
        for group in self.compiled.groups:
            seen = set()
            keep = []
            depends = dependencies(group.expression, group.u_category, group.v_category)
            for m, c in enumerate(group.instances):
                key = (self._signature(c.frame, self.index[c.u], depends.position_only_u),
                       self._signature(c.frame_of_v, self.index[c.v], depends.position_only_v))
                if key not in seen:
                    seen.add(key)
                    keep.append(m)
            # merged only where the terms are the same: the same template (its weight, λ, tolerance and kind of
            # cost, not only its name), target distance and closure, and the same stage (a chair's facing of its
            # table is coarse, a customer's of the same table is not)
            t = group.template
            coarse = self._coarse(group, depends.reads_u, depends.reads_v)
            key = (t.key, t.kind, t.weight, t.lam, t.tolerance, t.at_least, t.between, group.D, depends.key, coarse)
            merged.setdefault(key, []).append((group, keep))
            reads.setdefault(key, (depends.reads_u, depends.reads_v))
        self.groups: list[ConstraintGroup] = []
        self._group_reads: list[tuple[int, int]] = []  # the pose columns (bit masks) each group reads of u and v
        for key, parts in merged.items():
            instances = [group.instances[m] for group, keep in parts for m in keep]
            self.groups.append(_regroup(parts[0][0], instances, self.index))
            self._group_reads.append(reads[key])
        # the coarse stage's groups: positions, and orientations that turn nothing but furniture (a mirror facing
        # its user, a chair turned to what its sitter watches, a fixture facing the room): furniture turns in 2D,
        # so where it stands and which way it faces are settled together, before the fine stage
        self.coarse = [key[-1] for key in merged]

    def _coarse(self, group: ConstraintGroup, u_reads: int, v_reads: int) -> bool:
        """Whether a group is a term of the coarse stage: a position, or an orientation that turns nothing but
        furniture (its instances' yaw and head reads are furniture's)."""
        if group.kind == "position":
            return True
        if group.kind != "orientation":
            return False
        cats, turns = self.compiled.categories, _BIT[YAW] | _BIT[HEAD]
        return all(not reads & turns or all(cats[self.index[i]].kind == "furniture" for i in names)
                   for names, reads in (({c.u for c in group.instances}, u_reads),
                                        ({c.v for c in group.instances}, v_reads)))

    def in_stage(self, gi: int, stage: str) -> bool:
        """Whether group ``gi`` is a term of the stage: in 2D :attr:`coarse`; in 3D every position and
        orientation group."""
        if stage == STAGE_2D:
            return self.coarse[gi]
        return self.groups[gi].kind in ("position", "orientation")

    def partners(self) -> list[list[tuple[int, int, int, float, int]]]:
        """Per variable: (frame, own instance, partner instance, reach, outline) for each of its constraints.

        ``reach`` is how far from the partner's position the variable's instance may stand: the
        target distance plus the partner's radius (a boundary distance is measured from its edge); for
        an orientation, 2 m. ``outline`` indexes :attr:`outlines` when the constraint measures the own
        instance's distance to the partner's boundary or to one of its sides (-1 otherwise): proposals
        then land just outside that outline, where the constraint can be met (behind a desk, not at its
        far end). A variable that places others (a chair its sitter) also gets their partners, with
        itself as the own instance: moving the chair is how the sitter gets there.
        """
        cats = self.compiled.categories
        out: list[list] = [[] for _ in self.variables]
        self.outlines: list[tuple[np.ndarray, np.ndarray, np.ndarray, float]] = []
        known: dict[tuple, int] = {}
        for group in self.groups:
            if group.kind == "position" and group.template.at_least:
                continue  # keeping away from v: a place near it is what such a constraint refuses
            label = _outline_label(group.expression) if group.kind == "position" else None
            for c in group.instances:
                u, v = self.index[c.u], self.index[c.v]
                partner = self.compiled.category(c.frame_of_v, v)  # a lying partner: its lying body
                reach = max(group.D, 0.1) + partner.radius if group.kind == "position" else 2.0
                outline = -1
                if label is not None:
                    key = (cats[v].name, partner is not cats[v], label, group.D)
                    if key not in known:
                        known[key] = self._outline(partner, label, group.D)
                    outline = known[key]
                if c.v_frame is not None or c.u == c.v:  # a placement: the partner would be the instance itself
                    continue
                for own, other in ((u, v), (v, u)):
                    line = outline if own == u else -1
                    vi = self.var_of[c.frame, own]
                    out[vi].append((c.frame, own, other, reach, line))
                    chain, placed = [own], own
                    while self.variables[self.var_of[c.frame, placed]].kind == "attached":
                        placed = self._parents[(c.frame, placed)][0]
                        chain.append(placed)
                    if placed != own and other not in chain:
                        out[self.var_of[c.frame, placed]].append((c.frame, placed, other, reach, line))
        return out

    def _outline(self, category: Category, label: tuple[str, str | None], D: float) -> int:
        """Add a category's boundary (``("boundary", None)``) or side (``("side", name)``) to
        :attr:`outlines` as segments in its local frame, their outward normals, cumulative lengths and the
        constraint's target distance; its index, or -1 where the category has no such outline."""
        fp = category.footprint
        if label[0] == "side":
            points = category.sides.get(label[1])
            if not points or len(points) < 2:
                return -1
            pts = np.asarray(points, dtype=float)
            a, b = pts[:-1], pts[1:]
        else:
            poly = fp.polygon()
            if poly is None:  # a circle, as a 24-gon
                t = np.linspace(0.0, 2 * np.pi, 25)[:-1]
                poly = np.stack([fp.offset[0] + fp.radius * np.cos(t), fp.offset[1] + fp.radius * np.sin(t)], 1)
            pts = np.asarray(poly, dtype=float)
            a, b = pts, np.roll(pts, -1, axis=0)
        d = b - a
        length = np.hypot(d[:, 0], d[:, 1])
        keep = length > 1e-9
        if not keep.any():
            return -1
        a, d, length = a[keep], d[keep], length[keep]
        normal = np.stack([d[:, 1], -d[:, 0]], axis=1) / length[:, None]
        centre = np.asarray(fp.centroid(), dtype=float)
        mid = a + d / 2
        flip = np.einsum("ij,ij->i", normal, mid - centre) < 0  # outward: away from the footprint's centre
        normal[flip] *= -1
        self.outlines.append((a, d, normal, np.cumsum(length) / length.sum(), float(D)))
        return len(self.outlines) - 1

    def group(self, vi: int) -> list[int]:
        """The characters a group move of furniture variable ``vi`` carries along (cached): the variables,
        placed in the room by their own position and yaw, of the characters that a constraint ties to it
        or to what it places (a barber at the barber chair, or at the customer sitting in it; see
        :meth:`partners`). Empty for anything but a free furniture with a position and a yaw."""
        groups = self.__dict__.get("_groups_of")
        if groups is None:
            outlines = self.__dict__.get("outlines")
            rows = self.partners()
            if outlines is not None:  # partners() rebuilds the same outlines: keep the list callers hold
                self.outlines = outlines
            cats = self.compiled.categories
            groups = []
            for owner, var in enumerate(self.variables):
                out: set[int] = set()
                if var.kind == "free" and cats[var.instance].kind == "furniture" and \
                        {"x", "y", "yaw"} <= var.params.keys():
                    for frame, _, other, _, _ in rows[owner]:
                        member = int(self.var_of[frame, other])
                        mv = self.variables[member]
                        if member != owner and mv.character and mv.kind == "free" and {"x", "y"} <= mv.params.keys():
                            out.add(member)
                groups.append(sorted(out))
            self._groups_of = groups
        return groups[vi]

    def children(self, vi: int) -> list[int]:
        """Surface-bound variables that may rest on variable ``vi``'s instance (items on a table)."""
        var = self.variables[vi]
        out = []
        for k in var.frames:
            for child in self._children.get((k, var.instance), []):
                cv = self.var_of[k, child]
                if self.variables[cv].kind == "surface" and cv not in out:
                    out.append(cv)
        return out

    def surface_coordinates(self, vi: int, params: np.ndarray, x: np.ndarray, y: np.ndarray,
                            parent_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Local coordinates (in [-1, 1]) of world points ``(x, y)`` on the surface that surface variable
        ``vi`` has chosen in each row of ``params``, its parent posed at ``parent_pose`` ``(B, 5)``."""
        var = self.variables[vi]
        choice = np.zeros(len(params), dtype=np.intp)
        if "surface" in var.params:
            choice = np.clip(np.floor(params[:, var.params["surface"]]).astype(np.intp), 0, len(var.candidates) - 1)
        rows = self.surfaces[np.array([r for _, r in var.candidates], dtype=np.intp)[choice]]
        # on the room's floor the frame is the room's, whatever pose the caller read for parent -1
        parent_pose = np.where((rows[:, 0] < 0)[:, None], 0.0, parent_pose)
        dx, dy = x - parent_pose[:, X], y - parent_pose[:, Y]
        cos, sin = np.cos(parent_pose[:, YAW]), np.sin(parent_pose[:, YAW])
        lx, ly = cos * dx + sin * dy, -sin * dx + cos * dy
        radius, vertices = self._extent_shapes([var.instance])
        if "yaw" in var.params:
            turn = params[:, var.params["yaw"]]
        else:
            turn = np.array([self._fit_yaw(var.instance, var.candidates[c][1]) for c in choice])
        turns = np.stack([self._fitting_turns(var.instance, r) for _, r in var.candidates])
        _, ex, ey = _fitting(turn[:, None], radius, vertices, rows[:, 3:4], rows[:, 4:5], turns, (choice[:, None],))
        hx = np.maximum(rows[:, 3] - ex[:, 0], 1e-9)
        hy = np.maximum(rows[:, 4] - ey[:, 0], 1e-9)
        return np.clip((lx - rows[:, 1]) / hx, -1, 1), np.clip((ly - rows[:, 2]) / hy, -1, 1)

    def chosen_parent(self, vi: int, params: np.ndarray) -> np.ndarray:
        """The instance a surface variable rests on, per row of ``params``: -1 for the room's floor (whose
        pose :meth:`surface_coordinates` takes to be the origin's, whatever it is given)."""
        var = self.variables[vi]
        parents = np.array([p for p, _ in var.candidates], dtype=np.intp)
        if "surface" not in var.params:
            return np.full(len(params), parents[0])
        return parents[np.clip(np.floor(params[:, var.params["surface"]]).astype(np.intp), 0, len(parents) - 1)]

    def polish(self, params: np.ndarray, sweeps: int = 2, variables=None, seek: bool = False) -> np.ndarray:
        """A deterministic local search on one parameter vector: each variable (of ``variables``, default
        all) in turn takes the best of a small pattern of nearby values (turns of up to 20 degrees, shifts
        of up to 5 cm), judged by the terms it touches. It never raises the cost: the current value is
        one of the candidates. An item on a top also tries the four turns square to the top (a bag along a
        narrow counter), and one that may rest on the floor shifts of up to 5 cm there too.

        With ``seek`` the cost it judges by is the constraints' own plus a count of the unmet terms, each
        eased in from ``SEEK`` of its tolerance (a collision counts ``collision_weight`` terms): the
        annealing's sum of costs settles where conflicting terms balance, often each a little beyond its
        tolerance (a guest 16 degrees off the desk it should face, at 15); this pass trades slack that met
        terms have for unmet ones, and never a collision for a constraint."""
        x = np.array(params, dtype=float, copy=True)
        # the trials' states, kept equal to the current state but in the rows the last step changed: only those
        # rows are decoded and copied again (a copy of the whole state per trial costs as much as a large snippet)
        trials = _Trials(self.decode(x[None])[0], max(len(self._TURNS), len(self._SHIFTS), 1 + len(self._SQUARE)))
        for _ in range(sweeps):
            for vi, roles, pattern, kind in self._polish_steps(variables):
                columns = np.array([self.variables[vi].params[r] for r in roles])
                if pattern is self._SQUARE:
                    x = self._square_up(vi, x, trials, seek)
                    continue
                trial = np.repeat(x[None], len(pattern), axis=0)
                trial[:, columns] = self.clip_columns(x[columns] + pattern, columns)
                trial_state = self.decode_move(trial, trials.states(len(pattern)), vi, kind)
                best = int(np.argmin(self.local_cost(trial_state, vi, 1.0, STAGE_3D, kind, seek)))
                x = trial[best]
                trials.keep(best, self.local(vi, kind).rows)
        return x

    def finish(self, params: np.ndarray) -> np.ndarray:
        """The polish every solve ends with: two plain sweeps over every variable, then two met-seeking ones."""
        return self.polish(self.polish(params), seek=True)

    _TURNS = np.radians(np.arange(-20, 21, 2.5))[:, None]
    _SHIFTS = np.array([(dx, dy) for dx in (-0.05, -0.02, 0, 0.02, 0.05) for dy in (-0.05, -0.02, 0, 0.02, 0.05)])
    _SQUARE = np.array([0.0, np.pi / 2, np.pi, -np.pi / 2])[:, None]

    def _polish_steps(self, variables=None):
        """(variable, roles, pattern, kind of move) of one polish sweep."""
        for vi in range(len(self.variables)) if variables is None else variables:
            var = self.variables[vi]
            for roles, pattern, kind in ((("yaw",), self._TURNS, "yaw"), (("head",), self._TURNS, "head"),
                                         (("x", "y"), self._SHIFTS, "position"),
                                         (("sx", "sy"), self._SHIFTS * 4, "position")):
                if all(r in var.params for r in roles):
                    yield int(vi), roles, pattern, kind
            if var.kind == "surface" and "yaw" in var.params:
                yield int(vi), ("yaw",), self._SQUARE, "all"
            if var.kind == "surface" and any(r == self.floor_row for _, r in var.candidates):
                # the room's floor is metres wide: shifts of up to 5 cm there, not the tops' fraction of a top
                yield int(vi), ("sx", "sy"), self._SHIFTS / self.surfaces[self.floor_row, 3:5], "position"

    def _square_up(self, vi: int, x: np.ndarray, trials: _Trials, seek: bool = False):
        """The polish step of an item on a top: the current parameters, or the item turned in place square to
        the top (four turns, each keeping its world position where the turn lets it), whichever costs least."""
        var = self.variables[vi]
        state = trials.current()
        trial = np.repeat(x[None], 1 + len(self._SQUARE), axis=0)
        trial[1:, var.params["yaw"]] = self._SQUARE[:, 0]
        k = var.frames[0]
        here = state[0, k, var.instance].copy()
        parent = state[0, k, int(self.chosen_parent(vi, x[None])[0])].copy()
        sx, sy = self.surface_coordinates(vi, trial[1:], np.full(len(self._SQUARE), here[X]),
                                          np.full(len(self._SQUARE), here[Y]), np.repeat(parent[None], 4, axis=0))
        trial[1:, var.params["sx"]], trial[1:, var.params["sy"]] = sx, sy
        trial_state = self.decode_move(trial, trials.states(len(trial)), vi, "all")
        best = int(np.argmin(self.local_cost(trial_state, vi, 1.0, STAGE_3D, "all", seek)))
        trials.keep(best, self.local(vi, "all").rows)
        return trial[best]

    def polish_evaluations(self, sweeps: int = 2, variables=None) -> int:
        """How many states :meth:`polish` evaluates."""
        return sweeps * sum(len(pattern) + (pattern is self._SQUARE) for _, _, pattern, _ in
                            self._polish_steps(variables))

    # -- incremental evaluation ----------------------------------------------------------------------------

    def changed(self, vi: int, kind: str = "all") -> np.ndarray:
        """``(F, N)``: the pose columns (bit masks) that a move of ``kind`` on variable ``vi`` can change
        in each keyframe and instance: the moved instance's own in its frames and, through the attachment
        hierarchy, those of everything placed on it. A head turn changes only its own head column; a
        group move (:meth:`group`) changes everything of the furniture and of the characters it carries."""
        if kind == "group":  # the furniture's and its group's poses, every column of them
            out = self.changed(vi, "all")
            for member in self.group(vi):
                out |= self.changed(member, "all")
            return out
        var = self.variables[vi]
        out = np.zeros((self.n_frames, self.n_instances), dtype=np.int64)
        mask = MOVE_COLUMNS[kind]
        if var.kind == "surface" and mask & _BIT[YAW]:
            mask |= XY  # its place on the surface depends on its turn (see _extents)
        stack = [(k, var.instance, mask) for k in var.frames]
        while stack:
            k, i, mask = stack.pop()
            if int(out[k, i]) | mask == int(out[k, i]):
                continue
            out[k, i] |= mask
            below = (XY if mask & (XY | _BIT[YAW]) else 0) | (mask & (_BIT[Z] | _BIT[YAW]))
            if below:
                stack.extend((k, child, below) for child in self._children.get((k, i), []))
        return out

    @staticmethod
    def _touched(changed: np.ndarray, frames, a, b, reads_a, reads_b, frames_b=None) -> np.ndarray:
        """Which terms (over rows ``(frames, a)`` and ``(frames_b, b)``, ``frames_b`` being ``frames`` unless
        given, reading those columns) a change sees."""
        frames = np.asarray(frames, dtype=np.intp)
        if not len(frames):
            return np.zeros(0, dtype=bool)
        frames_b = frames if frames_b is None else np.asarray(frames_b, dtype=np.intp)
        return ((changed[frames, np.asarray(a, dtype=np.intp)] & reads_a)
                | (changed[frames_b, np.asarray(b, dtype=np.intp)] & reads_b)) != 0

    def _readers(self) -> tuple[list[_Readers], _Readers, _Readers]:
        """The terms by the pose rows they read (cached): one index per group, one per stage's collider pairs."""
        readers = self.__dict__.get("_reader_index")
        if readers is None:
            N = self.n_instances
            groups = [_Readers(N, group.frames, group.u_index, group.v_index, u_reads, v_reads, group.v_frames)
                      for group, (u_reads, v_reads) in zip(self.groups, self._group_reads, strict=True)]
            readers = self._reader_index = (_Readers.joined(groups), _Readers(N, *self._floor_reads),
                                            _Readers(N, *self._band_reads))
        return readers

    def touched_terms(self, vi: int, kind: str = "all"):
        """What a move of ``kind`` on variable ``vi`` can change: per group, the ascending indices of its instances
        that read a changed column (``[(group index, indices), ...]``, groups with none left out), and those of the
        2D and the 3D stage's collider pairs. The terms :meth:`_touched` keeps, found from the changed pose rows
        (:class:`_Readers`) rather than by testing every term: a move sees a few of a large snippet's terms."""
        cache = self.__dict__.setdefault("_touched_cache", {})
        if (vi, kind) in cache:  # (both stages' incidence asks for every variable's)
            return cache[(vi, kind)]
        changed = self.changed(vi, kind)
        flat = changed.reshape(-1)
        rows = np.flatnonzero(flat)
        masks = flat[rows]
        (groups, starts), floor, bands = self._readers()
        # every group's terms at once, numbered group after group: split back into each group's own indices
        found = groups.touched(rows, masks)
        owner = np.searchsorted(starts, found, side="right") - 1
        bounds = [0, *(np.flatnonzero(np.diff(owner)) + 1).tolist(), len(found)] if len(found) else [0]
        kept = [(int(owner[a]), found[a:b] - starts[owner[a]]) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        cache[(vi, kind)] = kept, floor.touched(rows, masks), bands.touched(rows, masks)
        return cache[(vi, kind)]

    def local(self, vi: int, kind: str = "all") -> LocalTerms:
        """The constraint instances and collider pairs that a move of ``kind`` on variable ``vi`` can
        change, and the decoder of the pose rows it changes (cached). A term is left out when none of the
        columns it reads changes: ``dist(u.position, v.position)`` ignores a turn, a centred circle band
        ignores its owner's yaw, only head-forward terms see a head turn."""
        key = (vi, kind)
        cache = self.__dict__.setdefault("_local_cache", {})
        if key in cache:
            return cache[key]
        kept, floor_pairs, band_pairs = self.touched_terms(vi, kind)
        groups = [self.groups[gi].subset(at) for gi, at in kept]
        floor = self.floor_pairs.take(floor_pairs)
        bands = self.band_pairs.take(band_pairs)
        rows = self.changed(vi, kind) != 0
        decoder = self._make_decoder(rows, kind == "head")
        # where the local terms sit in the stage's term vector (term_costs), in local order
        places = {}
        for stage, pairs in ((STAGE_2D, np.concatenate([p.order for p in floor.parts] or [np.zeros(0, np.intp)])),
                             (STAGE_3D, np.concatenate([p.order for p in bands.parts] or [np.zeros(0, np.intp)]))):
            offsets, pair_place, _, _ = self.term_layout(stage)
            index = [offsets[gi] + m for gi, m in kept if gi in offsets] + [pair_place[pairs]]
            places[stage] = np.concatenate(index).astype(np.intp)
        coarse = [g for g, (gi, _) in zip(groups, kept, strict=True) if self.coarse[gi]]
        cache[key] = LocalTerms(coarse, groups, floor, bands, decoder,
                                places[STAGE_2D], places[STAGE_3D], np.flatnonzero(rows))
        return cache[key]

    def term_layout(self, stage: str):
        """The stage's term vector (see :meth:`term_costs`): the offset of each group's instances in it
        (by group index), the place of each collider pair (in the order given to the pair list), and
        each term's weight and tolerance (cached)."""
        cache = self.__dict__.setdefault("_term_layout", {})
        if stage in cache:
            return cache[stage]
        offsets, weights, tolerance, n = {}, [], [], 0
        for gi, group in enumerate(self.groups):
            if self.in_stage(gi, stage):
                offsets[gi] = n
                n += len(group.instances)
                weights += [group.template.weight] * len(group.instances)
                tolerance += [group.tolerance] * len(group.instances)
        colliders = self.floor_pairs if stage == STAGE_2D else self.band_pairs
        pairs = len(colliders)
        place = np.zeros(pairs, dtype=np.intp)
        at = n
        for part in colliders.parts:  # penetration lists the pairs part by part
            place[part.order] = at + np.arange(len(part.order))
            at += len(part.order)
        weights += [self.collision_weight] * pairs
        tolerance += [COLLISION_TOLERANCE] * pairs
        cache[stage] = (offsets, place, np.array(weights), np.array(tolerance))
        return cache[stage]

    def local_term_costs(self, state: np.ndarray, vi: int, lam: float | None, stage: str,
                         kind: str = "all") -> np.ndarray:
        """``(B, L)``: the unweighted costs (constraint costs, penetration depths) of the terms that a move
        of ``kind`` on variable ``vi`` can change, in the order of ``local(vi, kind).terms(stage)``."""
        terms = self.local(vi, kind)
        parts = [group.costs(state, lam) for group in (terms.groups_2d if stage == STAGE_2D else terms.groups_3d)]
        pairs = terms.floor if stage == STAGE_2D else terms.bands
        if len(pairs):
            parts.append(pairs.penetration(state))
        if not parts:
            return np.zeros((state.shape[0], 0))
        return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1)

    def local_cost(self, state: np.ndarray, vi: int, lam: float | None, stage: str, kind: str = "all",
                   seek: bool = False) -> np.ndarray:
        """The part of :meth:`cost` that a move of ``kind`` on variable ``vi`` can change, for a batch of
        decoded states. With ``seek`` (:meth:`polish`'s second pass), each term also costs its weight times
        how unmet it is (:func:`_unmet_share`: 0 within ``SEEK`` of its tolerance, 1 at it and beyond), a
        collision ``collision_weight`` times that."""
        terms = self.local(vi, kind)
        total = np.zeros(state.shape[0])
        for group in terms.groups_2d if stage == STAGE_2D else terms.groups_3d:
            if seek:
                costs = group.costs(state, lam)
                total += group.template.weight * (costs.sum(axis=1) + _unmet_share(costs, group.tolerance).sum(axis=1))
            else:
                total += group.cost(state, lam)
        pairs = terms.floor if stage == STAGE_2D else terms.bands
        if len(pairs):
            depth = pairs.penetration(state)
            total += self.collision_weight * depth.sum(axis=1)
            if seek:
                total += self.collision_weight * _unmet_share(depth, COLLISION_TOLERANCE).sum(axis=1)
        return total

    def term_costs(self, state: np.ndarray, lam: float | None, stage: str, weighted: bool = True) -> np.ndarray:
        """Every term of the stage's cost, ``(B, T)``: each constraint instance, then each collider pair's
        penetration, weighted as in :meth:`cost` (or not), in the order of :meth:`incidence`."""
        parts = [group.costs(state, lam) for gi, group in enumerate(self.groups) if self.in_stage(gi, stage)]
        parts.append(self.collision_depth(state, stage))
        out = np.concatenate(parts, axis=1)
        return out * self.term_layout(stage)[2] if weighted else out

    def violations(self, params: np.ndarray, stage: str) -> np.ndarray:
        """``(B, T)``: which terms of :meth:`term_costs` are unmet (a constraint beyond its tolerance, a
        collision deeper than 1 cm) in each parameter vector."""
        state = self.decode(params)
        parts = [group.costs(state, 1.0) > group.tolerance for gi, group in enumerate(self.groups)
                 if self.in_stage(gi, stage)]
        parts.append(self.collision_depth(state, stage) > COLLISION_TOLERANCE)
        return np.concatenate(parts, axis=1)

    def incidence(self, stage: str) -> Incidence:
        """``(T, V)``, sparse (:class:`Incidence`): 1 where a move of variable v can change term t of
        :meth:`term_costs` (cached), for the variables the stage moves (:meth:`movable`; the others' columns are
        empty: a later group's problem holds a variable for each of the many instances pinned round it, which no
        move changes). A term is changed by the few variables that place the rows it reads, so a dense matrix of a
        large snippet would be nearly all zeros: terms times variables, 8 bytes each."""
        cache = self.__dict__.setdefault("_incidence", {})
        if stage in cache:
            return cache[stage]
        offsets, pair_place, weights, _ = self.term_layout(stage)
        rows, columns = [], []
        for vi in self.movable(stage):
            kept, floor, bands = self.touched_terms(vi, "all")
            places = [offsets[gi] + at for gi, at in kept if gi in offsets]
            places.append(pair_place[floor if stage == STAGE_2D else bands])
            places = np.concatenate(places)
            rows.append(places)
            columns.append(np.full(len(places), vi, dtype=np.intp))
        rows = np.concatenate(rows) if rows else np.zeros(0, dtype=np.intp)
        columns = np.concatenate(columns) if columns else np.zeros(0, dtype=np.intp)
        shape = (len(weights), len(self.variables))
        cache[stage] = Incidence(rows, columns, shape)
        return cache[stage]

    def orient_greedily(self, params: np.ndarray, directions: int = 16, sweeps: int = 2) -> np.ndarray:
        """Starting orientations for the fine stage: each variable's yaw (then head) in turn takes the best
        of ``directions`` evenly spaced angles, for every row of the batch at once (rows that repeat
        another, as a population after selection does, are worked out once). Furniture keeps its yaw: the
        coarse stage turned it."""
        X, again = np.unique(np.asarray(params, dtype=float), axis=0, return_inverse=True)
        B = X.shape[0]
        # each row's trials (directions of them, one after the other), equal to the row's state but in the rows the
        # last step changed: only those are decoded and copied again (see polish)
        buffer = np.repeat(self.decode(X), directions, axis=0)
        flat = buffer.reshape(B * directions, -1, 5)
        angles = np.linspace(-np.pi, np.pi, directions, endpoint=False)
        # furniture keeps the yaw the coarse stage gave it, with where it stands (its turning terms are there)
        furniture = [self.compiled.categories[var.instance].kind == "furniture" for var in self.variables]
        for _ in range(sweeps):
            for vi, var in enumerate(self.variables):
                for role in ("yaw", "head"):
                    if role not in var.params or role == "yaw" and furniture[vi]:
                        continue
                    p = var.params[role]
                    trial = np.repeat(X, directions, axis=0)
                    values = np.tile(angles, B)
                    if role == "head":
                        values = np.clip(values, -HEAD_LIMIT, HEAD_LIMIT)
                    trial[:, p] = values
                    self.decode_move(trial, buffer, vi, role)
                    cost = self.local_cost(buffer, vi, 1.0, STAGE_3D, role).reshape(B, directions)
                    pick = np.arange(B) * directions + np.argmin(cost, axis=1)
                    X = trial[pick]
                    rows = self.local(vi, role).rows
                    flat[:, rows] = np.repeat(flat[pick][:, rows], directions, axis=0)
        return X[again.reshape(-1)]

    # -- cost ----------------------------------------------------------------------------------------------

    def constraint_cost(self, state: np.ndarray, lam: float | None, stage: str) -> np.ndarray:
        total = np.zeros(state.shape[0])
        for gi, group in enumerate(self.groups):
            if self.in_stage(gi, stage):
                total += group.cost(state, lam)
        return total

    def collision_depth(self, state: np.ndarray, stage: str) -> np.ndarray:
        """(B, P) penetration depth per collider pair of the stage."""
        pairs = self.floor_pairs if stage == STAGE_2D else self.band_pairs
        return pairs.penetration(state)

    def cost(self, params: np.ndarray, lam: float | None = 1.0, stage: str = STAGE_3D) -> np.ndarray:
        """Total cost ``(B,)``: weighted constraint costs (Eq. 6, Eq. 7) plus collision penetration."""
        state = self.decode(params)
        penetration = self.collision_depth(state, stage).sum(axis=1)
        return self.constraint_cost(state, lam, stage) + self.collision_weight * penetration

    def stage_report(self, state: np.ndarray, stage: str) -> list[tuple]:
        """(constraint instance, cost, satisfied) of every constraint a stage optimises, in one state."""
        if stage != STAGE_2D:
            return [(c, cost, ok) for c, cost, ok in self.compiled.report(state)
                    if c.kind in ("position", "orientation")]
        coarse = set()
        for group in self.compiled.groups:  # every instance, those counted once across linked frames included
            depends = dependencies(group.expression, group.u_category, group.v_category)
            if self._coarse(group, depends.reads_u, depends.reads_v):
                coarse.update(id(c) for c in group.instances)
        return [(c, cost, ok) for c, cost, ok in self.compiled.report(state) if id(c) in coarse]

    def met(self, params: np.ndarray, stage: str) -> np.ndarray:
        """Whether every constraint of the stage is within tolerance and nothing collides: ``(B,)``."""
        state = self.decode(params)
        ok = np.ones(state.shape[0], dtype=bool)
        for gi, group in enumerate(self.groups):
            if self.in_stage(gi, stage):
                ok &= (group.costs(state, 1.0) <= group.tolerance).all(axis=1)
        depth = self.collision_depth(state, stage)
        return ok & (depth <= COLLISION_TOLERANCE).all(axis=1)

    def clip(self, params: np.ndarray) -> np.ndarray:
        """Wrap angles into (-π, π] and clip everything else into bounds."""
        out = np.array(params, dtype=float, copy=True)
        out[..., self.circular] = (out[..., self.circular] + np.pi) % (2 * np.pi) - np.pi
        return np.clip(out, self.lower, self.upper)

    def clip_columns(self, values: np.ndarray, columns) -> np.ndarray:
        """:meth:`clip` for the given parameter columns only: ``values`` is ``(..., len(columns))``, or
        ``(...)`` for one column given as an integer."""
        if np.ndim(columns) == 0:
            return self.clip_columns(np.asarray(values)[..., None], [columns])[..., 0]
        columns = np.asarray(columns)
        out = np.array(values, dtype=float, copy=True)
        circular = self.circular[columns]
        if circular.any():
            out[..., circular] = (out[..., circular] + np.pi) % (2 * np.pi) - np.pi
        return np.clip(out, self.lower[columns], self.upper[columns])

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
        # in a room of its own outline, what stands on the floor starts on it: a position in the bounding box's
        # notch (an L's missing corner) is drawn again, up to 20 times
        if self._floor_outline is not None:
            for var in self.variables:
                if "x" not in var.params:
                    continue
                cols = [var.params["x"], var.params["y"]]
                for _ in range(20):
                    out = ~self.inside_floor(X0[:, cols[0]], X0[:, cols[1]])
                    if not out.any():
                        break
                    X0[np.ix_(out, cols)] = rng.uniform(self.lower[cols], self.upper[cols], size=(int(out.sum()), 2))
        # what stands against a wall starts against a random one, facing the room
        for var in self.variables:
            if self.walled[var.instance] and {"x", "y", "yaw"} <= var.params.keys() and self.walls.segments:
                x, y, yaw = self.wall_move(rng, var.instance, batch, turns=False)
                cols = [var.params["x"], var.params["y"]]
                X0[:, cols] = np.clip(np.stack([x, y], axis=1), self.lower[cols], self.upper[cols])
                X0[:, var.params["yaw"]] = yaw
        return X0

    def inside_floor(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether points ``(x, y)`` lie on the room's floor: inside its outline (even-odd rule; on an edge
        counts either way), everywhere in a rectangular room (its bounds keep positions in it)."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if self._floor_outline is None:
            return np.ones(np.broadcast(x, y).shape, dtype=bool)
        a, b = self._floor_outline, np.roll(self._floor_outline, -1, axis=0)
        inside = np.zeros(np.broadcast(x, y).shape, dtype=bool)
        for (ax, ay), (bx, by) in zip(a.tolist(), b.tolist(), strict=True):
            if ay == by:
                continue
            straddles = (ay > y) != (by > y)
            inside ^= straddles & (x < ax + (y - ay) * (bx - ax) / (by - ay))
        return inside

    def wall_move(self, rng: np.random.Generator, i: int, batch: int, turns: bool = True,
                  here: tuple[np.ndarray, np.ndarray] | None = None, step: float = 0.3):
        """``batch`` random poses of instance i flush against the walls (a segment drawn by its length), facing
        the room or, with ``turns``, a quarter turn from it a quarter of the time each way and back. Given
        its positions ``here`` (x, y arrays), half of the rows slide instead: along the nearest wall, by a
        normal step of ``step`` metres, facing the room."""
        segments, lengths = self._wall_segments, self._wall_lengths
        piece = rng.choice(len(lengths), size=batch, p=lengths / lengths.sum())
        along = rng.random(batch)
        turn = np.zeros(batch)
        if turns:
            turn = np.where(rng.random(batch) < 0.5, 0.0, rng.integers(1, 4, size=batch).astype(float))
        if here is not None:
            a, e = segments[:, 0], segments[:, 1] - segments[:, 0]
            qx, qy = here[0][:, None] - a[None, :, 0], here[1][:, None] - a[None, :, 1]
            t = np.clip((qx * e[:, 0] + qy * e[:, 1]) / np.maximum(lengths ** 2, 1e-12), 0.0, 1.0)
            gap = np.hypot(qx - t * e[:, 0], qy - t * e[:, 1])
            nearest = np.argmin(gap, axis=1)
            slide = rng.random(batch) < 0.5
            piece = np.where(slide, nearest, piece)
            moved = t[np.arange(batch), nearest] + rng.normal(0.0, step, size=batch) / lengths[nearest]
            along = np.where(slide, np.clip(moved, 0.0, 1.0), along)
            turn = np.where(slide, 0.0, turn)
        return wall_poses(self.compiled.categories[i], segments, self._wall_normals, piece, along, turn)


class _Trials:
    """A batch of trial states of one parameter vector (:meth:`Problem.polish`): every row equal to the current
    state but where the last step decoded its trials, which :meth:`keep` sets from the trial kept."""

    def __init__(self, state: np.ndarray, size: int):
        self.buffer = np.repeat(state[None], size, axis=0)  # (size, F, N, 5)
        self.flat = self.buffer.reshape(size, -1, 5)

    def states(self, count: int) -> np.ndarray:
        """The first ``count`` trial states (a view, to decode a step's trials into)."""
        return self.buffer[:count]

    def current(self) -> np.ndarray:
        """``(1, F, N, 5)``: the current state (a view)."""
        return self.buffer[:1]

    def keep(self, best: int, rows: np.ndarray) -> None:
        """Trial ``best`` becomes the current state: its pose ``rows`` (flat keyframe * N + instance, the rows the
        step changed) are copied into every trial."""
        self.flat[:, rows] = self.flat[best, rows]


class Incidence:
    """A sparse 0/1 matrix ``(T, V)`` as the (row, column) places of its ones, each at most once: what the solver
    asks of :meth:`Problem.incidence`, its columns (``m[:, columns]``), products with a vector either way
    (``m @ v``, ``m.T @ w``) and, for tests, ``toarray()``. (scipy.sparse did this, and took 0.2 s to import.)"""

    def __init__(self, rows: np.ndarray, columns: np.ndarray, shape: tuple[int, int]):
        self.rows, self.columns = np.asarray(rows, dtype=np.intp), np.asarray(columns, dtype=np.intp)
        self.shape = tuple(shape)

    @property
    def T(self) -> Incidence:
        return Incidence(self.columns, self.rows, self.shape[::-1])

    def __getitem__(self, key) -> Incidence:
        rows, columns = key
        if rows != slice(None):
            raise IndexError("an incidence matrix takes columns only: m[:, columns]")
        columns = np.asarray(columns, dtype=np.intp).reshape(-1)
        where = np.full(self.shape[1], -1, dtype=np.intp)
        where[columns] = np.arange(len(columns))
        keep = where[self.columns] >= 0
        return Incidence(self.rows[keep], where[self.columns[keep]], (self.shape[0], len(columns)))

    def __matmul__(self, vector: np.ndarray) -> np.ndarray:
        vector = np.asarray(vector, dtype=float)
        return np.bincount(self.rows, weights=vector[self.columns], minlength=self.shape[0])

    def toarray(self) -> np.ndarray:
        out = np.zeros(self.shape)
        out[self.rows, self.columns] = 1.0
        return out


class _Readers:
    """One family of terms (a group's constraint instances, a stage's collider pairs) by the pose rows they read:
    each term reads a row of u (or a) with one bit mask of columns and a row of v (or b) with another. Sorted by
    row, so that the terms a change reaches are found by bisection in the rows it changes, not by testing all of
    them (:meth:`Problem._touched` does the same test on every term)."""

    def __init__(self, n_instances: int, frames, a, b, reads_a, reads_b, frames_b=None):
        frames = np.asarray(frames, dtype=np.intp)
        frames_b = frames if frames_b is None else np.asarray(frames_b, dtype=np.intp)
        count = len(frames)
        rows = np.concatenate([frames * n_instances + np.asarray(a, dtype=np.intp),
                               frames_b * n_instances + np.asarray(b, dtype=np.intp)])
        masks = np.concatenate([np.broadcast_to(np.asarray(reads_a, dtype=np.int64), (count,)),
                                np.broadcast_to(np.asarray(reads_b, dtype=np.int64), (count,))])
        order = np.argsort(rows, kind="stable")
        self.rows, self.masks = rows[order], masks[order]
        self.terms = np.concatenate([np.arange(count), np.arange(count)])[order]

    @classmethod
    def joined(cls, families: list[_Readers]) -> tuple[_Readers, np.ndarray]:
        """The families as one, each family's terms numbered after the ones before it, and where each family's
        numbers start: one search finds what a change reaches in all of them."""
        sizes = [int(f.terms.max(initial=-1)) + 1 for f in families]
        starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.intp)
        out = cls.__new__(cls)
        rows = np.concatenate([f.rows for f in families] or [np.zeros(0, dtype=np.intp)])
        order = np.argsort(rows, kind="stable")
        out.rows = rows[order]
        out.masks = np.concatenate([f.masks for f in families] or [np.zeros(0, dtype=np.int64)])[order]
        out.terms = np.concatenate([f.terms + start for f, start in zip(families, starts, strict=False)]
                                   or [np.zeros(0, dtype=np.intp)])[order]
        return out, starts

    def touched(self, rows: np.ndarray, masks: np.ndarray) -> np.ndarray:
        """The ascending indices of the terms that read one of the flat pose rows ``rows`` (keyframe * N +
        instance) in one of the columns of its ``masks``."""
        start = np.searchsorted(self.rows, rows, side="left")
        count = np.searchsorted(self.rows, rows, side="right") - start
        total = int(count.sum())
        if not total:
            return np.zeros(0, dtype=np.intp)
        at = np.repeat(start - np.cumsum(count) + count, count) + np.arange(total)
        hit = (self.masks[at] & np.repeat(masks, count)) != 0
        return np.unique(self.terms[at[hit]])


@dataclass
class _Decoder:
    """How to compute some pose rows from parameters: direct copies, then derived rows level by level."""

    direct: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None  # (columns, keyframes, instances, params)
    levels: list[tuple]  # per level: (rigid arrays or None, surface arrays or None)


@dataclass
class LocalTerms:
    """What one kind of move on one variable can change (see :meth:`Problem.local`)."""

    groups_2d: list[ConstraintGroup]  # the coarse stage's groups (Problem.coarse)
    groups_3d: list[ConstraintGroup]  # all of them
    floor: BandPairs  # the 2D stage's footprint pairs
    bands: BandPairs
    decoder: _Decoder
    places_2d: np.ndarray  # where each term sits in the stage's term vector (Problem.term_layout)
    places_3d: np.ndarray
    rows: np.ndarray = None  # the flat pose rows (keyframe * N + instance) the move can change, ascending

    def places(self, stage: str) -> np.ndarray:
        return self.places_2d if stage == STAGE_2D else self.places_3d


def _apply(decoder: _Decoder, params: np.ndarray, state: np.ndarray, surfaces: np.ndarray) -> None:
    """Write the rows ``decoder`` covers into ``state`` ``(B, F, N, 5)`` from ``params`` ``(B, dim)``."""
    if decoder.direct is not None:
        column, f, n, p = decoder.direct
        state[:, f, n, column] = params[:, p]
    B = params.shape[0]
    for rigid, surface in decoder.levels:
        if rigid is not None:
            f, child, parent, ox, oy, h, turns = rigid
            P = state[:, f, parent]
            yaw = P[..., YAW]
            c, s = np.cos(yaw), np.sin(yaw)
            state[:, f, child, X] = P[..., X] + c * ox - s * oy
            state[:, f, child, Y] = P[..., Y] + s * ox + c * oy
            state[:, f, child, Z] = P[..., Z] + h
            if turns is None:
                state[:, f, child, YAW] += yaw  # a child's yaw is kept in its parent's frame
            else:  # ... but a lying character's is its bed's turned by its place to lie: it has none of its own
                state[:, f, child, YAW] = np.where(np.isnan(turns), state[:, f, child, YAW] + yaw, yaw + turns)
        if surface is not None:
            (f, child, surface_param, multi, sx_param, sy_param, count, cand_parent, cand_row, entries, yaw_param,
             radius, vertices, cand_fit, cand_turns) = surface
            choice = np.zeros((B, len(f)), dtype=np.intp)
            if multi.any():
                raw = params[:, surface_param[multi]]
                choice[:, multi] = np.clip(np.floor(raw).astype(np.intp), 0, count[multi] - 1)
            parent = cand_parent[entries, choice]  # (B, E)
            row = surfaces[cand_row[entries, choice]]  # (B, E, 6)
            P = state[np.arange(B)[:, None], f[None, :], parent]
            if (parent < 0).any():  # the room's floor: the origin, facing +x
                P = np.where((parent < 0)[..., None], 0.0, P)
            # the item's centre ranges over the surface's box shrunk by the item's extent at its turn, so that
            # its whole footprint stays on a box top (and in a round one: the box is the circle's inner square)
            turn = np.where(yaw_param >= 0, params[:, yaw_param], cand_fit[entries, choice])  # relative to the top
            turn, ex, ey = _fitting(turn, radius, vertices, row[..., 3], row[..., 4], cand_turns, (entries, choice))
            lx = row[..., 1] + params[:, sx_param] * np.maximum(row[..., 3] - ex, 0.0)
            ly = row[..., 2] + params[:, sy_param] * np.maximum(row[..., 4] - ey, 0.0)
            yaw = P[..., YAW]
            c, s = np.cos(yaw), np.sin(yaw)
            state[:, f, child, X] = P[..., X] + c * lx - s * ly
            state[:, f, child, Y] = P[..., Y] + s * lx + c * ly
            state[:, f, child, Z] = P[..., Z] + row[..., 5]
            state[:, f, child, YAW] = turn + yaw


def _fitting(turn, radius, vertices, half_x, half_y, table, index):
    """Turns of items on tops made to fit: where a footprint turned by ``turn`` ``(B, E)`` overflows the
    top's box (half sizes ``(B, E)``) along an axis, the nearest turn at which it fits (``table[*index,
    bin]``: :meth:`Problem._fitting_turns` by 1-degree bin; nan: none fits, and the turn stays). Returns
    the turns and the footprints' extents at them (see :func:`_extents`)."""
    ex, ey = _extents(turn, radius, vertices)
    over = (ex > half_x + 1e-12) | (ey > half_y + 1e-12)
    if over.any():
        wrapped = (turn + np.pi) % (2 * np.pi) - np.pi
        bins = np.clip(np.floor(np.degrees(wrapped) + 180.0).astype(np.intp), 0, 359)
        snapped = table[(*index, bins)]
        use = over & ~np.isnan(snapped)
        if use.any():
            turn = np.where(use, snapped, turn)
            ex, ey = _extents(turn, radius, vertices)
    return turn, ex, ey


def _anchor_of(parent, a):
    """The anchor of ``parent`` (a category) that attachment ``a`` holds its child at: the seat it sits on (of the
    parent's ``seats``), the hand that holds it, the place to lie; None for any other anchor."""
    if a.anchor == "seat":
        return parent.seats[a.hand % len(parent.seats)] if parent.seats else parent.seat
    if a.anchor == "hand":
        hands = parent.hands or (parent.hand,)
        return hands[a.hand % len(hands)]
    return parent.lie if a.anchor == LIE else None


def _offer(rows: list[tuple[int, int]], room: dict[int, int]) -> tuple[tuple[int, int], ...]:
    """The (parent, surface row) places an item is offered: those whose top has ``room`` left (or no capacity),
    taking one place on each; all of them where every one is full (the check reports the overfilled top)."""
    kept = [(p, r) for p, r in rows if r not in room or room[r] > 0]
    if not kept:
        return tuple(rows)
    for _, r in kept:
        if r in room:
            room[r] -= 1
    return tuple(kept)


def _reaches(rests_on: dict[int, set[int]], start: int, goal: int) -> bool:
    """Whether instance ``start`` rests on ``goal``, directly or through what it rests on (``rests_on``)."""
    stack, seen = [start], set()
    while stack:
        node = stack.pop()
        if node == goal:
            return True
        if node not in seen:
            seen.add(node)
            stack.extend(rests_on.get(node, ()))
    return False


def _overlap(low_a: float, high_a: float, low_b: float, high_b: float) -> bool:
    """Whether two height ranges overlap by more than touching."""
    return min(high_a, high_b) - max(low_a, low_b) > 1e-9


def _box(footprint) -> tuple[float, float, float, float]:
    """The box of a surface of this footprint (a top, the floor under a furniture) that what rests on it keeps
    within, in its owner's frame: (centre x, centre y, half x, half y), a polygon's bounding box, a circle's
    inner square."""
    if footprint.shape == "circle":
        h = footprint.radius / np.sqrt(2)
        return footprint.offset[0], footprint.offset[1], h, h
    poly = np.asarray(footprint.polygon())
    lo, hi = poly.min(0), poly.max(0)
    return (*((lo + hi) / 2), *((hi - lo) / 2))


def _inscribed(category) -> float:
    """How near a wall an instance's position may come at its best turn: the least half-extent of its
    footprint and bands along its own axes."""
    out = 0.0
    for fp in [category.footprint] + [band.footprint for band in category.bands]:
        poly = fp.polygon()
        if poly is None:
            ox, oy = fp.offset
            out = max(out, fp.radius + min(abs(ox), abs(oy)))
        else:
            xs, ys = [x for x, _ in poly], [y for _, y in poly]
            out = max(out, min(max(abs(v) for v in xs), max(abs(v) for v in ys)))
    return out


def wall_poses(category, segments: np.ndarray, normals: np.ndarray, piece: np.ndarray, along: np.ndarray,
               turn: np.ndarray):
    """Poses flush against walls (``segments`` ``(S, 2, 2)``, outward ``normals`` ``(S, 2)``): for each row, wall
    segment ``piece`` at ``along`` (0 to 1 of its length) and a quarter turn ``turn`` (0: facing into the
    room), the position at which the turned footprint touches the wall. ``(x, y, yaw)`` arrays."""
    a, b = segments[piece, 0], segments[piece, 1]
    normal = normals[piece]  # out of the room
    yaw = np.arctan2(-normal[:, 1], -normal[:, 0]) + turn * (np.pi / 2)
    poly = category.footprint.polygon()
    points = np.asarray(poly if poly is not None else [category.footprint.offset], dtype=float)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    wx = c * points[None, :, 0] - s * points[None, :, 1]
    wy = s * points[None, :, 0] + c * points[None, :, 1]
    reach = np.max(wx * normal[:, :1] + wy * normal[:, 1:], axis=1)  # how far it reaches toward the wall
    if poly is None:
        reach = reach + category.footprint.radius
    point = a + (b - a) * along[:, None]
    x = point[:, 0] - normal[:, 0] * reach
    y = point[:, 1] - normal[:, 1] * reach
    return x, y, (yaw + np.pi) % (2 * np.pi) - np.pi


def _band_reach(category) -> float:
    """The radius around an instance's position that holds its footprint and every band's."""
    out = category.radius
    for band in category.bands:
        fp = band.footprint
        poly = fp.polygon()
        out = max(out, float(np.hypot(*fp.offset)) + fp.radius if poly is None else
                  max(float(np.hypot(x, y)) for x, y in poly))
    return out


def _extents(yaw: np.ndarray, radius: np.ndarray, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How far footprints turned by ``yaw`` ``(B, E)`` (relative to their surface) reach from their
    position along the surface's x and y axes, either way: ``(B, E)`` each (see :meth:`Problem._extent_shapes`)."""
    c, s = np.cos(yaw)[..., None], np.sin(yaw)[..., None]
    vx, vy = vertices[..., 0], vertices[..., 1]
    ex = np.abs(c * vx - s * vy).max(axis=-1)
    ey = np.abs(s * vx + c * vy).max(axis=-1)
    return np.maximum(ex, radius), np.maximum(ey, radius)


def _regroup(group: ConstraintGroup, instances: list, index: dict[str, int]) -> ConstraintGroup:
    """A group of the same template and closure over other constraint instances."""
    if instances == group.instances:
        return group
    out = replace(group, instances=list(instances))
    out.finalise(index)
    return out


def _outline_label(expression) -> tuple[str, str | None] | None:
    """Whether a position expression measures to v's boundary or one of its sides: ``("boundary", None)``,
    ``("side", name)`` or ``None``."""
    found = None
    for node in ast.walk(expression):
        if isinstance(node, ast.Attr) and isinstance(node.target, ast.Name) and node.target.name == "v":
            if node.name == "side":
                return ("side", node.label)
            if node.name == "boundary":  # (not v.footprint: overhang(u.footprint, v.footprint) wants u inside)
                found = ("boundary", None)
    return found
