"""Colliders: footprints on the floor for the coarse 2D stage, height-banded footprints for the fine 3D stage.

Both compute a penetration depth in metres per colliding pair, for a batch of states at once. In 3D
two bands collide only where their world height ranges overlap, so a sitter's legs (0-0.6 m) pass
under a table top (0.70-0.75 m) while the torso may not cross it (section 6.2.2).

A pair may instead be a *passage* pair (``widths``): two fixtures on the floor, whose gap should be closed or at
least a walker wide. Its term is :func:`passage_cost` of the gap between the two footprints, in metres like a
depth, so that the backends treat it as one more collider.
"""

from __future__ import annotations

import numpy as np

from dsl.geometry import Footprint
from snippet.state import YAW, X, Y, Z

CIRCLE, BOX = 0, 1
_CULL_FROM = 16  # pairs in a part from which its evaluation first drops the pairs too far apart to meet
_SPARSE = 3  # where at most a third of a part's (pair, state) entries are near, those entries are computed alone


def _band_shape(footprint: Footprint) -> tuple[int, float, float, float, float]:
    """(type, offset x, offset y, half x or radius, half y) of a footprint; polygons use their box."""
    if footprint.shape == "circle":
        ox, oy = footprint.offset
        return CIRCLE, ox, oy, footprint.radius, footprint.radius
    poly = np.asarray(footprint.polygon())
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    centre = (lo + hi) / 2
    half = (hi - lo) / 2
    return BOX, float(centre[0]), float(centre[1]), float(half[0]), float(half[1])


def passage_cost(gap: np.ndarray, width) -> np.ndarray:
    """How far a gap between two footprints is from a closed one or a passage ``width`` wide: ``min(gap, width -
    gap)`` for a gap in (0, width), else 0 (touching or overlapping: the collision's business; wide enough).

    >>> passage_cost(np.array([-0.1, 0.0, 0.1, 0.25, 0.4, 0.5, 0.9]), 0.5).round(3).tolist()
    [0.0, 0.0, 0.1, 0.25, 0.1, 0.0, 0.0]
    """
    gap = np.asarray(gap, dtype=float)
    return np.clip(np.minimum(gap, width - gap), 0.0, None)


class _Part:
    """Band pairs of one shape combination: ``cc`` (two circles), ``bc`` (a box and a circle) or ``bb``; with
    ``width`` (one per pair), passage pairs of that combination (:func:`passage_cost`), else colliders."""

    # what each pair has of its own, a row each: a part of some of the pairs takes these rows as they are
    _PER_PAIR = ("order", "frames", "a", "b", "shape_a", "shape_b", "check", "rests", "ox_a", "oy_a", "hx_a", "hy_a",
                 "lo_a", "hi_a", "ox_b", "oy_b", "hx_b", "hy_b", "lo_b", "hi_b", "radius", "reach2")

    def __init__(self, kind, order, frames, a, b, shape_a, shape_b, check, rests, width=None):
        self.kind, self.order, self.frames, self.a, self.b = kind, order, frames, a, b
        self.shape_a, self.shape_b, self.check, self.rests = shape_a, shape_b, check, rests
        self.width = width
        # constants, read once per evaluation: the part computes with one row per pair and one column per state,
        # so each pair's constants are a column (P, 1)
        self.ox_a, self.oy_a, self.hx_a, self.hy_a, self.lo_a, self.hi_a = (shape_a[:, c, None].copy()
                                                                            for c in range(1, 7))
        self.ox_b, self.oy_b, self.hx_b, self.hy_b, self.lo_b, self.hi_b = (shape_b[:, c, None].copy()
                                                                            for c in range(1, 7))
        self.radius = (shape_b[:, 3] + (shape_a[:, 3] if kind == "cc" else 0.0))[:, None]
        # how far apart two positions may be with the pair still meeting (a passage: still narrower than its
        # width): each band's reach from its owner's position, a box's half diagonal or a circle's radius beyond
        # its offset. Pairs further apart than that in every state are not computed: their depth is 0 exactly
        reach = sum(np.hypot(shape[:, 1], shape[:, 2]) + np.where(shape[:, 0] == CIRCLE, shape[:, 3],
                                                                  np.hypot(shape[:, 3], shape[:, 4]))
                    for shape in (shape_a, shape_b))
        reach = reach + (0.0 if width is None else width) + 1e-6
        self.reach2 = (reach * reach)[:, None]
        self._index()

    def _flags(self) -> None:
        self.checked = bool(self.check.any())  # whether any pair's height ranges may miss each other
        self.resting = bool(np.isfinite(self.rests).any())  # whether a pair is exempt where one rests on the other
        # which trigonometry the part needs: offsets turn with their owner, boxes are turned. Each pair's
        # formula depends only on its own shapes, so a pair costs the same bits in any subset of pairs
        self.offset_a = bool(np.any(self.ox_a) or np.any(self.oy_a))
        self.offset_b = bool(np.any(self.ox_b) or np.any(self.oy_b))
        self.turn_a = self.kind != "cc"
        self.turn_b = self.kind == "bb"

    def _index(self) -> None:
        """What the part's pairs share: its flags and its pose rows (from the pairs' own rows)."""
        frames, a, b = self.frames, self.a, self.b
        self._flags()
        # the pose rows the part reads, each once: many pairs share one (a sitter against every table band)
        n = int(max(a.max(initial=0), b.max(initial=0))) + 1
        rows, where = np.unique(np.concatenate([frames * n + a, frames * n + b]), return_inverse=True)
        self.row_frames, self.row_instances = rows // n, rows % n
        self.in_a, self.in_b = where[:len(frames)], where[len(frames):]
        # the broad phase first tests each pair of pose rows once, at the largest reach of its band pairs (a walker
        # against a table: one test for all of their bands), then only the band pairs of the rows found near
        count = len(self.row_frames)
        rows, self.row_pair = np.unique(self.in_a * count + self.in_b, return_inverse=True)
        self.row_pair = self.row_pair.reshape(-1)
        self.pair_a, self.pair_b = rows // count, rows % count
        self._pair_reach()

    def select(self, keep: np.ndarray) -> _Part | None:
        keep = keep[self.order]
        if not keep.any():
            return None
        return self.take(np.flatnonzero(keep))

    def take(self, at: np.ndarray) -> _Part:
        """The part of the pairs at the ascending positions ``at`` of this part: each pair's rows taken as they are
        (the same numbers as building the part from those pairs), what they share worked out again."""
        out = _Part.__new__(_Part)
        out.kind = self.kind
        for name in self._PER_PAIR:
            setattr(out, name, getattr(self, name)[at])
        out.width = None if self.width is None else self.width[at]
        out._index_within(self, at)
        return out

    def _index_within(self, whole: _Part, at: np.ndarray) -> None:
        """:meth:`_index` of the pairs at positions ``at`` of ``whole``, from ``whole``'s own: its pose rows and
        pairs of rows that those pairs use, kept in ``whole``'s order (which is theirs sorted), instead of sorting
        them again. The same arrays as :meth:`_index` makes (a move's part, taken from a large snippet's many pairs,
        is built once per stage and kind of move, a few iterations' worth of work on a later group's coarse stage)."""
        self._flags()
        in_a, in_b = whole.in_a[at], whole.in_b[at]
        used = np.zeros(len(whole.row_frames), dtype=bool)
        used[in_a] = True
        used[in_b] = True
        rows = np.flatnonzero(used)  # ascending: whole's rows are sorted by (frame, instance), so these are too
        renumber = np.cumsum(used) - 1
        self.row_frames, self.row_instances = whole.row_frames[rows], whole.row_instances[rows]
        self.in_a, self.in_b = renumber[in_a], renumber[in_b]
        # the pairs of rows, in whole's order: by first row, then second, as the renumbered rows sort them too
        pair_used = np.zeros(len(whole.pair_a), dtype=bool)
        pair_used[whole.row_pair[at]] = True
        self.pair_a, self.pair_b = renumber[whole.pair_a[pair_used]], renumber[whole.pair_b[pair_used]]
        self.row_pair = (np.cumsum(pair_used) - 1)[whole.row_pair[at]]
        self._pair_reach()

    def _pair_reach(self) -> None:
        """Each pair of pose rows' reach: the largest squared reach of its band pairs, a column (the broad phase's)."""
        reach2 = np.zeros(len(self.pair_a))
        np.maximum.at(reach2, self.row_pair, self.reach2[:, 0])
        self.pair_reach2 = reach2[:, None]

    def _turned(self):
        """The part's pose rows whose yaw some pair reads (a side with a box or an offset band), and each pair's
        place among them on either side (-1 where that side reads no yaw): a walker's circle against a table reads
        only the table's yaw, so a move's trigonometry need not take the cosine of every walker row (cached)."""
        cache = self.__dict__.get("_turned_rows")
        if cache is None:
            sides = [rows for rows, reads in ((self.in_a, self.turn_a or self.offset_a),
                                              (self.in_b, self.turn_b or self.offset_b)) if reads]
            turned = np.unique(np.concatenate(sides)) if sides else np.zeros(0, dtype=np.intp)
            place = np.full(len(self.row_frames), -1, dtype=np.intp)
            place[turned] = np.arange(len(turned))
            cache = self._turned_rows = (turned, place[self.in_a], place[self.in_b])
        return cache

    def _reader(self, state: np.ndarray):
        """A function of a pose column that gives that column of the part's pose rows, ``(rows, B)`` and contiguous
        (a pair's gathers then copy whole rows), each gathered from ``state`` ``(B, F, N, 5)`` once; the state's rows
        flat, and each part row's start in them."""
        B, _, n, width = state.shape
        flat = state.reshape(B, -1)
        starts = self.__dict__.get("_starts")
        if starts is None or starts[0] != (n, width):
            starts = self._starts = ((n, width), (self.row_frames * n + self.row_instances) * width)
        start, columns = starts[1], {}

        def column(c: int) -> np.ndarray:
            if c not in columns:
                columns[c] = np.ascontiguousarray(flat.take(start + c, axis=1).T)
            return columns[c]
        return column, flat, start

    def penetration(self, state: np.ndarray) -> np.ndarray:
        column, flat, start = self._reader(state)
        if len(self.frames) >= _CULL_FROM:  # a broad phase: only the pairs near enough to meet in some state
            x, y = column(X), column(Y)
            if len(self.pair_a) < len(self.frames):  # rows first: a pair of rows too far apart for its widest bands
                dx = x.take(self.pair_b, axis=0) - x.take(self.pair_a, axis=0)
                dy = y.take(self.pair_b, axis=0) - y.take(self.pair_a, axis=0)
                candidates = np.flatnonzero((dx * dx + dy * dy < self.pair_reach2).any(axis=1)[self.row_pair])
            else:
                candidates = np.arange(len(self.frames))
            # then each candidate band pair at its own reach, in each state: the same pairs as testing all of them
            dx = x.take(self.in_b[candidates], axis=0) - x.take(self.in_a[candidates], axis=0)
            dy = y.take(self.in_b[candidates], axis=0) - y.take(self.in_a[candidates], axis=0)
            within = dx * dx + dy * dy < self.reach2[candidates]
            entries = int(np.count_nonzero(within))
            B = state.shape[0]
            if entries * _SPARSE <= len(self.frames) * B:  # few (pair, state) near: each of those alone
                out = np.zeros((B, len(self.frames)))
                if entries:
                    at, states = np.nonzero(within)
                    at = candidates[at]
                    out[states, at] = self._depth_entries(flat, start, at, states)
                return out
            near = np.zeros(len(self.frames), dtype=bool)
            near[candidates] = within.any(axis=1)
            count = int(near.sum())
            if count < len(near):
                out = np.zeros((B, len(near)))
                if count:
                    out[:, near] = self._depth(column, flat, start, np.flatnonzero(near)).T
                return out
        return self._depth(column, flat, start, None).T

    def _depth(self, column, flat: np.ndarray, start: np.ndarray, at: np.ndarray | None) -> np.ndarray:
        """The depths (or passage costs) of the pairs at positions ``at`` of the part (None: all), ``(len(at), B)``,
        from the part's pose columns (:meth:`_reader`): each pair's by its own shapes, the same in any subset."""
        def of(values):
            return values if at is None or np.ndim(values) == 0 else values[at]
        x, y = column(X), column(Y)
        in_a, in_b = of(self.in_a), of(self.in_b)
        trig, place_a, place_b = None, None, None
        if self.turn_a or self.offset_a or self.turn_b or self.offset_b:
            turned, place_a, place_b = self._turned()
            place_a, place_b = of(place_a), of(place_b)
            reads = (self.turn_a or self.offset_a) + (self.turn_b or self.offset_b)
            if at is not None and reads * len(at) < len(turned):  # fewer pairs than turned rows: each pair's own
                def trig(rows, _):
                    yaw = np.ascontiguousarray(flat.take(start[rows] + YAW, axis=1).T)
                    return np.cos(yaw), np.sin(yaw)
            else:  # each turned row's once
                yaw = np.ascontiguousarray(flat.take(start[turned] + YAW, axis=1).T)
                cos, sin = np.cos(yaw), np.sin(yaw)

                def trig(_, places):
                    return cos.take(places, axis=0), sin.take(places, axis=0)
        ax, ay, ac, as_ = _frame(x, y, trig, in_a, place_a, of(self.ox_a), of(self.oy_a), self.offset_a, self.turn_a)
        bx, by, bc, bs = _frame(x, y, trig, in_b, place_b, of(self.ox_b), of(self.oy_b), self.offset_b, self.turn_b)

        def heights():
            z = column(Z)
            return z.take(in_a, axis=0), z.take(in_b, axis=0)
        return self._meet(of, ax, ay, ac, as_, bx, by, bc, bs, heights)

    def _depth_entries(self, flat: np.ndarray, start: np.ndarray, at: np.ndarray, states: np.ndarray) -> np.ndarray:
        """The depths (or passage costs) ``(E,)`` of the pair at position ``at[e]`` of the part in state ``states[e]``,
        each entry e by the same formula, on the same numbers, as :meth:`_depth` computes it in that state: where few
        of a move's many (pair, state) entries are near (a walker's 48 candidates against an earlier table's many
        pinned chairs), only those are computed."""
        def of(values):  # a pair's constants, one row per entry: (E, 1), as the pose values are
            return values if np.ndim(values) == 0 else values[at]

        def value(rows, c):
            return flat[states, start[rows] + c][:, None]

        def side(rows, ox, oy, offset: bool, turn: bool):
            x, y = value(rows, X), value(rows, Y)
            if not (offset or turn):
                return x, y, None, None
            yaw = value(rows, YAW)
            c, s = np.cos(yaw), np.sin(yaw)
            if offset:
                x, y = _turned_offset(x, y, c, s, ox, oy)
            return x, y, c, s
        in_a, in_b = self.in_a[at], self.in_b[at]
        ax, ay, ac, as_ = side(in_a, of(self.ox_a), of(self.oy_a), self.offset_a, self.turn_a)
        bx, by, bc, bs = side(in_b, of(self.ox_b), of(self.oy_b), self.offset_b, self.turn_b)
        return self._meet(of, ax, ay, ac, as_, bx, by, bc, bs, lambda: (value(in_a, Z), value(in_b, Z)))[:, 0]

    def _meet(self, of, ax, ay, ac, as_, bx, by, bc, bs, heights) -> np.ndarray:
        """The depths (or passage costs) from both sides' world centres and yaws' cosines and sines, ``of`` the
        pairs' constants in the same rows, and ``heights()`` both sides' base heights."""
        dx, dy = bx - ax, by - ay
        hx_a, hy_a = of(self.hx_a), of(self.hy_a)
        if self.kind == "bb":
            pen = _box_box(dx, dy, ac, as_, hx_a, hy_a, bc, bs, of(self.hx_b), of(self.hy_b))
        elif self.kind == "bc":
            pen = _box_circle(dx, dy, ac, as_, hx_a, hy_a, of(self.radius))
        else:
            pen = of(self.radius) - np.sqrt(dx * dx + dy * dy)
        if self.width is not None:  # a passage: the gap, exact for two boxes (the separating axis' is less)
            gap = -pen
            if self.kind == "bb":
                gap = np.where(pen < 0.0, _box_gap(dx, dy, ac, as_, hx_a, hy_a, bc, bs, of(self.hx_b), of(self.hy_b)),
                               0.0)
            return passage_cost(gap, of(self.width)[:, None])  # a pair's width: a column, as its gap
        np.maximum(pen, 0.0, out=pen)
        if self.checked or self.resting:
            za, zb = heights()
        if self.checked:
            overlap = np.minimum(za + of(self.hi_a), zb + of(self.hi_b)) - np.maximum(za + of(self.lo_a),
                                                                                    zb + of(self.lo_b))
            pen[overlap <= 1e-9] = 0.0
        if self.resting:  # one rests on the other's top (food on the plate it may also lie beside): no collision
            pen[(np.abs((za - zb)[..., None] - of(self.rests)[:, None]) <= 1e-6).any(axis=-1)] = 0.0
        return pen


class BandPairs:
    """3D: pairs of height bands of instances in the same keyframe, split by shape types at build time.

    ``penetration`` lists the pairs part by part (:attr:`parts`), not in the order given; each part's
    ``order`` holds the pairs' places in that order. ``check`` says which pairs need their height
    ranges compared (default: all); a caller that knows two bands always share heights leaves it out.
    ``rests`` ``(P, R)`` gives, per pair, the heights of a's base above b's (nan: none) at which the two do not
    collide, one resting on the other's top: an item that may lie on a plate or beside it on the table is exempt
    from the plate only where it lies on it.
    ``widths`` ``(P,)`` makes the pairs with a width above 0 passage pairs (:func:`passage_cost` of their gap, at
    any height) and leaves the others colliders.
    """

    def __init__(self, frames, a, b, shape_a, shape_b, check=None, rests=None, widths=None):
        self.count = len(frames)
        check = np.ones(len(frames), dtype=bool) if check is None else np.asarray(check, dtype=bool)
        rests = np.full((len(frames), 1), np.nan) if rests is None else np.asarray(rests, dtype=float)
        widths = np.zeros(len(frames)) if widths is None else np.asarray(widths, dtype=float)
        passage = widths > 0
        self.parts = [*_parts(~passage, frames, a, b, shape_a, shape_b, check, rests),
                      *_parts(passage, frames, a, b, shape_a, shape_b, check, rests, widths)]

    def __len__(self):
        return self.count

    def select(self, keep: np.ndarray) -> BandPairs:
        """The pairs where the boolean mask ``keep`` (one entry per pair, in the given order) is true."""
        out = BandPairs.__new__(BandPairs)
        out.parts = [p for p in (part.select(keep) for part in self.parts) if p is not None]
        out.count = sum(len(p.frames) for p in out.parts)
        return out

    def take(self, pairs: np.ndarray) -> BandPairs:
        """:meth:`select` of the pairs at the ascending places ``pairs`` (in the given order), without a mask over
        all of them: a move's few pairs out of a large snippet's many."""
        where = self.__dict__.get("_where")
        if where is None:  # each pair's part and its position in that part
            part_of, at = np.zeros(self.count, dtype=np.intp), np.zeros(self.count, dtype=np.intp)
            for j, part in enumerate(self.parts):
                part_of[part.order] = j
                at[part.order] = np.arange(len(part.order))
            where = self._where = (part_of, at)
        pairs = np.asarray(pairs, dtype=np.intp)
        out = BandPairs.__new__(BandPairs)
        out.parts = []
        for j, part in enumerate(self.parts):
            mine = where[1][pairs[where[0][pairs] == j]]  # ascending, as the part's own order is
            if len(mine):
                out.parts.append(part.take(mine))
        out.count = sum(len(p.frames) for p in out.parts)
        return out

    def penetration(self, state: np.ndarray) -> np.ndarray:
        """(B, P) overlap depth of each band pair whose world height ranges overlap; a passage pair's
        :func:`passage_cost`."""
        out = [part.penetration(state) for part in self.parts]
        if not out:
            return np.zeros((state.shape[0], 0))
        return out[0] if len(out) == 1 else np.concatenate(out, axis=1)


def _parts(which, frames, a, b, shape_a, shape_b, check, rests, widths=None) -> list[_Part]:
    """The parts of the pairs where ``which`` holds, one per shape combination (a box first where one is a circle);
    with ``widths``, passage parts."""
    ta = shape_a[:, 0] if len(frames) else np.zeros(0)
    tb = shape_b[:, 0] if len(frames) else np.zeros(0)
    order = np.arange(len(frames))

    def width(mask):
        return None if widths is None else widths[mask]
    out = []
    cc = (ta == CIRCLE) & (tb == CIRCLE) & which
    if cc.any():
        out.append(_Part("cc", order[cc], frames[cc], a[cc], b[cc], shape_a[cc], shape_b[cc], check[cc], rests[cc],
                         width(cc)))
    circle_first = (ta == CIRCLE) & (tb == BOX) & which
    bc = ((ta == BOX) & (tb == CIRCLE) & which) | circle_first
    if bc.any():
        swap = circle_first[bc]  # put the box first
        turn = swap[:, None]
        first = (frames[bc], np.where(swap, b[bc], a[bc]), np.where(swap, a[bc], b[bc]),
                 np.where(turn, shape_b[bc], shape_a[bc]), np.where(turn, shape_a[bc], shape_b[bc]))
        out.append(_Part("bc", order[bc], *first, check[bc], np.where(turn, -rests[bc], rests[bc]), width(bc)))
    bb = (ta == BOX) & (tb == BOX) & which
    if bb.any():
        out.append(_Part("bb", order[bb], frames[bb], a[bb], b[bb], shape_a[bb], shape_b[bb], check[bb], rests[bb],
                         width(bb)))
    return out


def _frame(x, y, trig, rows, places, ox, oy, offset: bool, turn: bool):
    """World centre (x, y) of one side's band footprints, and the cosine and sine of their yaw where
    ``turn`` (else None), from the part's pose columns ``x``, ``y`` ``(rows, B)``: ``rows`` picks each pair's, and
    ``trig(rows, places)`` gives their yaw's cosine and sine (``places``: their places among the turned rows);
    ``offset`` says whether any band sits off its owner's centre."""
    x, y = x.take(rows, axis=0), y.take(rows, axis=0)
    if not (offset or turn):
        return x, y, None, None
    c, s = trig(rows, places)
    if offset:
        x, y = _turned_offset(x, y, c, s, ox, oy)
    return x, y, c, s


def _turned_offset(x, y, c, s, ox, oy):
    """The centre of a band offset by (ox, oy) from its owner at (x, y), turned by (c, s): the one formula both
    :meth:`_Part._depth` and :meth:`_Part._depth_entries` place offset bands with, so they give the same bits."""
    return x + c * ox - s * oy, y + s * ox + c * oy


def _box_circle(dx, dy, c, s, hx, hy, r):
    """Overlap of a box (half sizes hx, hy, turned by (c, s)) and a circle whose centre is (dx, dy) away."""
    lx = np.abs(c * dx + s * dy) - hx
    ly = np.abs(-s * dx + c * dy) - hy
    outside = np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))
    inside = np.minimum(np.maximum(lx, ly), 0.0)
    return r - (outside + inside)


def _box_box(dx, dy, c1, s1, hx1, hy1, c2, s2, hx2, hy2):
    """Separating-axis test: the smallest overlap over the four candidate axes (negative if separated)."""
    # |cos| and |sin| of the angle between the boxes give each box's extent along the other's axes
    cross = np.abs(c1 * c2 + s1 * s2)
    skew = np.abs(s1 * c2 - c1 * s2)
    overlap = None
    for ux, uy, r1, r2 in ((c1, s1, hx1, hx2 * cross + hy2 * skew), (-s1, c1, hy1, hx2 * skew + hy2 * cross),
                           (c2, s2, hx1 * cross + hy1 * skew, hx2), (-s2, c2, hx1 * skew + hy1 * cross, hy2)):
        gap = r1 + r2 - np.abs(ux * dx + uy * dy)
        overlap = gap if overlap is None else np.minimum(overlap, gap)
    return overlap


_CORNERS = np.array([1.0, 1.0, -1.0, -1.0]), np.array([1.0, -1.0, 1.0, -1.0])


def _box_gap(dx, dy, c1, s1, hx1, hy1, c2, s2, hx2, hy2):
    """The distance between two boxes that do not overlap (as :func:`_box_box` takes them): the least distance from
    a corner of one to the other, which is where two convex shapes apart come nearest."""
    u, v = _CORNERS
    out = None
    for cx, cy, ca, sa, hxa, hya, cb, sb, hxb, hyb in ((dx, dy, c1, s1, hx1, hy1, c2, s2, hx2, hy2),
                                                      (-dx, -dy, c2, s2, hx2, hy2, c1, s1, hx1, hy1)):
        # the second box's four corners (last axis), seen from the first box's centre
        cx, cy, ca, sa, cb, sb = (w[..., None] for w in (cx, cy, ca, sa, cb, sb))
        ux, vy = u * np.asarray(hxb)[..., None], v * np.asarray(hyb)[..., None]
        px, py = cx + cb * ux - sb * vy, cy + sb * ux + cb * vy
        gap = -_box_circle(px, py, ca, sa, np.asarray(hxa)[..., None], np.asarray(hya)[..., None], 0.0).max(axis=-1)
        out = gap if out is None else np.minimum(out, gap)
    return out


def footprint_row(category) -> tuple:
    """(type, ox, oy, hx, hy, low, high) of a category's whole footprint, at every height: the coarse 2D
    stage's collider."""
    return (*_band_shape(category.footprint), -np.inf, np.inf)


def band_rows(category) -> list[tuple]:
    """(type, ox, oy, hx, hy, low, high) for each band of a category."""
    return [(*_band_shape(b.footprint), b.low, b.high) for b in category.bands]
