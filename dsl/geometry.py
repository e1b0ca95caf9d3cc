"""Geometry declared by a spec: footprints, height bands, surfaces, named sides and anchor points.

Plain data in each category's local frame (+x forward, +y left, metres). No numpy here: the
constraint compiler turns these into arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Point2 = tuple[float, float]


@dataclass(frozen=True)
class Footprint:
    """A box (``size`` along x and y), a circle (``radius``) or a polygon (``vertices``), centred on
    ``offset`` in the owner's local frame."""

    shape: str  # "box" | "circle" | "polygon"
    size: Point2 | None = None
    radius: float | None = None
    vertices: tuple[Point2, ...] | None = None
    offset: Point2 = (0.0, 0.0)

    def polygon(self) -> tuple[Point2, ...] | None:
        """Vertices counter-clockwise in the local frame; ``None`` for a circle.

        Examples
        --------
        >>> Footprint("box", size=(2.0, 1.0)).polygon()
        ((1.0, -0.5), (1.0, 0.5), (-1.0, 0.5), (-1.0, -0.5))
        """
        ox, oy = self.offset
        if self.shape == "circle":
            return None
        if self.shape == "box":
            hx, hy = self.size[0] / 2, self.size[1] / 2
            corners = ((hx, -hy), (hx, hy), (-hx, hy), (-hx, -hy))
        else:
            corners = self.vertices
            if signed_area(corners) < 0:
                corners = tuple(reversed(corners))
        return tuple((x + ox, y + oy) for x, y in corners)

    def bounding_radius(self) -> float:
        """Radius of the smallest origin-centred circle holding the footprint (the 2D collider).

        >>> round(Footprint("box", size=(0.6, 0.8)).bounding_radius(), 3)
        0.5
        """
        if self.shape == "circle":
            return math.hypot(*self.offset) + self.radius
        return max(math.hypot(x, y) for x, y in self.polygon())

    def default_sides(self) -> dict[str, tuple[Point2, ...]]:
        """A box has the sides front (+x), back (-x), left (+y) and right (-y)."""
        if self.shape != "box":
            return {}
        (fx, fy0), (_, fy1), (bx, by1), (_, by0) = self.polygon()
        return {"front": ((fx, fy0), (fx, fy1)), "left": ((fx, fy1), (bx, by1)),
                "back": ((bx, by1), (bx, by0)), "right": ((bx, by0), (fx, fy0))}

    @property
    def area(self) -> float:
        """The footprint's area in square metres.

        >>> Footprint("box", size=(0.6, 1.1)).area, round(Footprint("circle", radius=0.1).area, 4)
        (0.66, 0.0314)
        """
        if self.shape == "circle":
            return math.pi * self.radius ** 2
        return abs(signed_area(self.polygon()))

    def centroid(self) -> Point2:
        if self.shape == "circle":
            return self.offset
        poly = self.polygon()
        return (sum(x for x, _ in poly) / len(poly), sum(y for _, y in poly) / len(poly))


def signed_area(vertices) -> float:
    """The signed area of a polygon (positive when counter-clockwise).

    >>> signed_area(((0, 0), (1, 0), (0, 1)))
    0.5
    """
    total = 0.0
    for (x0, y0), (x1, y1) in zip(vertices, vertices[1:] + vertices[:1], strict=True):
        total += x0 * y1 - x1 * y0
    return total / 2


def outline_points(footprint: Footprint, segments: int = 32) -> tuple[Point2, ...]:
    """A footprint's outline as polygon vertices, counter-clockwise: a circle's as a regular ``segments``-gon
    through the circle (what the spec checks measure a lying body against; the solver has its own shapes)."""
    if footprint.shape != "circle":
        return footprint.polygon()
    ox, oy = footprint.offset
    step = 2 * math.pi / segments
    return tuple((ox + footprint.radius * math.cos(i * step), oy + footprint.radius * math.sin(i * step))
                 for i in range(segments))


def point_in_polygon(point: Point2, vertices) -> bool:
    """Whether a point lies in a simple polygon or on its edge.

    >>> square = ((0, 0), (1, 0), (1, 1), (0, 1))
    >>> point_in_polygon((0.5, 0.5), square), point_in_polygon((1.0, 0.5), square), point_in_polygon((1.5, 0), square)
    (True, True, False)
    """
    x, y = point
    inside = False
    n = len(vertices)
    for i in range(n):
        (x0, y0), (x1, y1) = vertices[i], vertices[(i + 1) % n]
        if _segment_distance(point, (x0, y0), (x1, y1)) <= 1e-9:
            return True
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def polygons_meet(a, b, margin: float = 1e-3) -> bool:
    """Whether two simple polygons overlap by more than touching: the first shrunk towards its centroid by
    ``margin`` metres (a body resting against a headboard only touches it) crosses the second's edges, or one
    has a vertex inside the other.

    >>> square = ((0, 0), (1, 0), (1, 1), (0, 1))
    >>> polygons_meet(square, ((1, 0), (2, 0), (2, 1), (1, 1))), polygons_meet(square, ((0.9, 0), (2, 0), (2, 1)))
    (False, True)
    """
    cx, cy = sum(x for x, _ in a) / len(a), sum(y for _, y in a) / len(a)
    shrunk = []
    for x, y in a:
        d = math.hypot(x - cx, y - cy)
        f = max(d - margin, 0.0) / d if d > 0 else 0.0
        shrunk.append((cx + (x - cx) * f, cy + (y - cy) * f))
    if any(point_in_polygon(p, b) for p in shrunk) or any(_strictly_inside(p, shrunk) for p in b):
        return True
    for i in range(len(shrunk)):
        for j in range(len(b)):
            if _segments_cross(shrunk[i], shrunk[(i + 1) % len(shrunk)], b[j], b[(j + 1) % len(b)]):
                return True
    return False


def polygon_covers(outer, inner) -> bool:
    """Whether a simple polygon lies wholly in another (edges may touch): its vertices in it, and no edge of
    the other crossing it (a notch).

    >>> room = ((0, 0), (4, 0), (4, 4), (0, 4))
    >>> polygon_covers(room, ((1, 1), (4, 1), (4, 2), (1, 2))), polygon_covers(room, ((3, 1), (5, 1), (5, 2)))
    (True, False)
    """
    if not all(point_in_polygon(p, outer) for p in inner):
        return False
    if any(_strictly_inside(q, inner) for q in outer):
        return False
    return not any(_segments_cross(inner[i], inner[(i + 1) % len(inner)], outer[j], outer[(j + 1) % len(outer)])
                   for i in range(len(inner)) for j in range(len(outer)))


def chord(vertices, point: Point2, direction: Point2) -> tuple[float, float]:
    """How far a polygon reaches from ``point`` (inside it) along the unit ``direction`` and against it, to its
    boundary: ``(ahead, behind)``; the length of the place to lie of a bed along its body's line.

    >>> chord(((1.0, -0.5), (1.0, 0.5), (-1.0, 0.5), (-1.0, -0.5)), (0.25, 0.0), (-1.0, 0.0))
    (1.25, 0.75)
    """
    out = []
    for sign in (1.0, -1.0):
        dx, dy = sign * direction[0], sign * direction[1]
        best = math.inf
        n = len(vertices)
        for i in range(n):
            (x0, y0), (x1, y1) = vertices[i], vertices[(i + 1) % n]
            ex, ey = x1 - x0, y1 - y0
            denominator = dx * ey - dy * ex
            if abs(denominator) < 1e-12:
                continue
            wx, wy = x0 - point[0], y0 - point[1]
            t = (wx * ey - wy * ex) / denominator  # along the ray
            s = (wx * dy - wy * dx) / denominator  # along the edge
            if t >= -1e-12 and -1e-12 <= s <= 1 + 1e-12:
                best = min(best, max(t, 0.0))
        out.append(0.0 if best == math.inf else best)
    return out[0], out[1]


def _strictly_inside(point: Point2, vertices) -> bool:
    return point_in_polygon(point, vertices) and all(
        _segment_distance(point, vertices[i], vertices[(i + 1) % len(vertices)]) > 1e-9 for i in range(len(vertices)))


def _segments_cross(p: Point2, q: Point2, r: Point2, s: Point2) -> bool:
    """Whether segment pq properly crosses segment rs (touching at an end does not count)."""
    def side(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    d1, d2, d3, d4 = side(r, s, p), side(r, s, q), side(p, q, r), side(p, q, s)
    return d1 * d2 < -1e-18 and d3 * d4 < -1e-18


@dataclass(frozen=True)
class Band:
    """A collider of the fine 3D stage: a footprint extruded between two heights."""

    name: str
    low: float
    high: float
    footprint: Footprint


@dataclass(frozen=True)
class Surface:
    """A top surface at ``height`` (above its owner's base) that items can rest on: a table's top, a pot's inside,
    a tray's."""

    name: str
    height: float
    footprint: Footprint
    shares: bool = False  # what rests on or in it may overlap (ingredients mixing in a bowl)
    capacity: int | None = None  # at most this many items on or in it at once (None: as many as fit)
    headroom: float | None = None  # how tall an item fits on or in it (a shelf under the next one; None: any)


@dataclass(frozen=True)
class Side:
    """A named side of a footprint: an open polyline whose normals point away from the footprint's centroid."""

    points: tuple[Point2, ...]
    footprint: Footprint


@dataclass(frozen=True)
class Anchor:
    """A point of an instance (head, hand, seat): local planar offset and height."""

    height: float
    offset: Point2 = (0.0, 0.0)


@dataclass(frozen=True)
class LiePlace:
    """A furniture's place to lie (a bed, a couch, an examination couch): the point a lying body's centre goes
    to (``offset`` in the local frame, ``height`` above the furniture's base: the top of the mattress) and the
    way its head lies (``head``, a unit direction in the local frame). Like an :class:`Anchor`, it is a point
    (``v.lie`` in an expression).

    >>> bed = LiePlace(0.55, (0.0, 0.0), (-1.0, 0.0))     # the head towards the back (-x)
    >>> bed.turn                                           # the lying body faces its foot end, +x
    0.0
    >>> round(LiePlace(0.55, (0.0, 0.0), (0.0, 1.0)).turn, 6)   # head to the left: it faces right
    -1.570796
    """

    height: float
    offset: Point2
    head: Point2

    @property
    def turn(self) -> float:
        """The yaw of the lying body relative to the furniture: a lying character faces its foot end (as one
        propped up on the pillow looks), away from the way its head lies."""
        return math.atan2(-self.head[1], -self.head[0]) + 0.0


@dataclass(frozen=True)
class LyingBody:
    """A character's body lying down: a box ``length`` from head to foot, ``width`` across, ``depth`` high from
    where it lies. Its frame: the body's centre, facing its feet (+x towards the feet). A point of the standing
    body ``h`` up and ``x`` ahead lies ``length / 2 - h`` towards the feet from the centre and ``depth / 2 + x``
    up (the body tipped back by a quarter turn about its centre): the head, 1.6 m up, lies 0.75 m behind the
    centre of a 1.7 m body, towards the head end.

    >>> body = LyingBody(1.7, 0.4, 0.25)
    >>> body.point(Anchor(1.6, (0.05, 0.0)))
    Anchor(height=0.175, offset=(-0.75, 0.0))
    >>> body.footprint().polygon()[0]
    (0.85, -0.2)
    """

    length: float
    width: float
    depth: float

    def footprint(self) -> Footprint:
        return Footprint("box", size=(self.length, self.width))

    def point(self, anchor: Anchor) -> Anchor:
        """Where a point of the standing body (a head, a hand) is on the lying one."""
        return Anchor(round(self.depth / 2 + anchor.offset[0], 12),
                      (round(self.length / 2 - anchor.height, 12) + 0.0, anchor.offset[1]))


@dataclass(frozen=True)
class Door:
    """An opening in a wall: its centre ``at`` (on the wall) and its ``width``."""

    at: Point2
    width: float


@dataclass(frozen=True)
class Walls:
    """The room's walls: the segments of its outline that no door opens, each with its outward unit normal
    (pointing out of the room). ``walls`` in an expression (``dsl.signatures.NAMES``)."""

    segments: tuple[tuple[Point2, Point2], ...]
    normals: tuple[Point2, ...]


@dataclass(frozen=True)
class Room:
    """The venue's floor: a ``size`` (x, y) rectangle centred on the origin, or the simple polygon ``corners``
    (the spec's ``room.outline``; ``size`` is then the extent of its bounding box); its walls and its doors.

    Examples
    --------
    >>> room = Room((4.0, 2.0), (Door((0.0, -1.0), 1.0),))
    >>> room.outline()
    ((2.0, -1.0), (2.0, 1.0), (-2.0, 1.0), (-2.0, -1.0))
    >>> [(a, b) for a, b in room.walls().segments][-2:]          # the south wall, split by the door
    [((-2.0, -1.0), (-0.5, -1.0)), ((0.5, -1.0), (2.0, -1.0))]
    >>> room.walls().normals[-1]
    (0.0, -1.0)

    An L: its corners given either way round, kept counter-clockwise; its north wall is two segments.

    >>> bar = Room((4.0, 4.0), corners=((-2, -2), (-2, 2), (0, 2), (0, 0), (2, 0), (2, -2)))
    >>> bar.outline()[:3], bar.bounds
    (((2.0, -2.0), (2.0, 0.0), (0.0, 0.0)), (-2.0, -2.0, 2.0, 2.0))
    >>> bar.wall("north").segments
    (((2.0, 0.0), (0.0, 0.0)), ((0.0, 2.0), (-2.0, 2.0)))
    >>> bar.contains((1.0, 1.0)), bar.contains((-1.0, 1.0))
    (False, True)
    """

    size: Point2
    doors: tuple[Door, ...] = ()
    corners: tuple[Point2, ...] | None = None  # the outline's vertices, counter-clockwise; None: the rectangle

    def __post_init__(self):
        if self.corners is not None:
            corners = tuple((float(x), float(y)) for x, y in self.corners)
            if signed_area(corners) < 0:
                corners = tuple(reversed(corners))
            object.__setattr__(self, "corners", corners)

    @property
    def shaped(self) -> bool:
        """Whether the room is an outline of its own rather than the ``size`` rectangle."""
        return self.corners is not None

    def outline(self) -> tuple[Point2, ...]:
        """The floor's corners, counter-clockwise (as a footprint's ``polygon``)."""
        if self.corners is not None:
            return self.corners
        return Footprint("box", size=self.size).polygon()

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """The outline's bounding box, ``(x min, y min, x max, y max)``: ``±size / 2`` for a rectangle."""
        xs, ys = [x for x, _ in self.outline()], [y for _, y in self.outline()]
        return min(xs), min(ys), max(xs), max(ys)

    def contains(self, point: Point2) -> bool:
        """Whether a point lies on the floor (on its outline counts)."""
        return point_in_polygon(point, self.outline())

    def depth(self, point: Point2) -> float:
        """How far a point is inside the floor from its outline (negative outside): the room a body centred
        there has to every wall, doors or not."""
        corners = self.outline()
        gap = min(_segment_distance(point, a, b) for a, b in zip(corners, corners[1:] + corners[:1], strict=True))
        return gap if self.contains(point) else -gap

    def floor(self) -> Footprint:
        """The floor as a closed shape: ``room`` in an expression."""
        return Footprint("polygon", vertices=self.outline())

    def wall_of(self, point: Point2, tolerance: float = 1e-6) -> int | None:
        """The index of the outline edge (``outline()[i]`` to the next corner) that ``point`` lies on."""
        corners = self.outline()
        for i, (a, b) in enumerate(zip(corners, corners[1:] + corners[:1], strict=True)):
            if _segment_distance(point, a, b) <= tolerance:
                return i
        return None

    def walls(self) -> Walls:
        corners = self.outline()
        segments, normals = [], []
        for i, (a, b) in enumerate(zip(corners, corners[1:] + corners[:1], strict=True)):
            length = math.dist(a, b)
            ex, ey = (b[0] - a[0]) / length, (b[1] - a[1]) / length
            cuts = sorted((t - door.width / 2, t + door.width / 2) for door in self.doors
                          if self.wall_of(door.at) == i
                          for t in (ex * (door.at[0] - a[0]) + ey * (door.at[1] - a[1]),))
            start = 0.0
            for low, high in cuts + [(length, length)]:
                if low > start + 1e-9:
                    segments.append(((a[0] + ex * start, a[1] + ey * start), (a[0] + ex * low, a[1] + ey * low)))
                    normals.append((ey, -ex))  # counter-clockwise outline: outward is the edge turned clockwise
                start = max(start, high)
        return Walls(tuple(segments), tuple(normals))

    def wall(self, side: str) -> Walls:
        """One wall, its door openings cut out: the segments whose outward normal is ``north`` (+y), ``south``
        (-y), ``east`` (+x) or ``west`` (-x); ``north_wall`` and the others in an expression. An outline's slanted
        segments belong to none of them; an L has two segments facing north.

        >>> Room((4.0, 2.0), (Door((0.0, -1.0), 1.0),)).wall("south").segments
        (((-2.0, -1.0), (-0.5, -1.0)), ((0.5, -1.0), (2.0, -1.0)))
        """
        normal = WALL_NORMALS[side]
        walls = self.walls()
        keep = [i for i, n in enumerate(walls.normals) if abs(n[0] - normal[0]) + abs(n[1] - normal[1]) < 1e-9]
        return Walls(tuple(walls.segments[i] for i in keep), (normal,) * len(keep))


def outline_problem(corners) -> tuple[int | None, str] | None:
    """What makes ``corners`` no room's outline, with the corner it is at (``None``: the whole outline), or
    ``None``: fewer than three corners, two neighbours the same, edges that cross, touch or fold back (the
    outline of a room must be simple), or a zero area.

    >>> outline_problem(((0, 0), (2, 0), (0, 2), (2, 2)))      # a bow tie
    (1, 'its edge from corner 1 crosses (or touches) the edge from corner 3: an outline must be simple')
    >>> outline_problem(((0, 0), (2, 0), (2, 2))) is None
    True
    """
    n = len(corners)
    if n < 3:
        return None, f"an outline needs at least 3 corners, not {n}"
    for i in range(n):
        if math.dist(corners[i], corners[(i + 1) % n]) < 1e-6:
            return (i + 1) % n, f"corner {(i + 1) % n} is corner {i} again"
    edges = [(corners[i], corners[(i + 1) % n]) for i in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            (p, q), (r, s) = edges[i], edges[j]
            if j == i + 1 or (i == 0 and j == n - 1):  # neighbours share a corner: they must not fold back
                shared, far_i, far_j = (q, p, s) if j == i + 1 else (p, q, r)
                if _segment_distance(far_j, far_i, shared) < 1e-9 or _segment_distance(far_i, far_j, shared) < 1e-9:
                    return (j if j == i + 1 else i), f"the edges on either side of corner {j if j == i + 1 else i} " \
                        "fold back along each other"
                continue
            if _segments_cross(p, q, r, s) or min(_segment_distance(p, r, s), _segment_distance(q, r, s),
                                                  _segment_distance(r, p, q), _segment_distance(s, p, q)) < 1e-9:
                return i, (f"its edge from corner {i} crosses (or touches) the edge from corner {j}: an outline "
                           "must be simple")
    if abs(signed_area(corners)) < 1e-6:
        return None, "it encloses no area"
    return None


WALL_NORMALS: dict[str, Point2] = {"north": (0.0, 1.0), "south": (0.0, -1.0), "east": (1.0, 0.0), "west": (-1.0, 0.0)}


def _segment_distance(p: Point2, a: Point2, b: Point2) -> float:
    ex, ey = b[0] - a[0], b[1] - a[1]
    t = ((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / max(ex * ex + ey * ey, 1e-18)
    t = min(max(t, 0.0), 1.0)
    return math.hypot(p[0] - a[0] - t * ex, p[1] - a[1] - t * ey)
