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
    """The venue's floor: a ``size`` (x, y) rectangle centred on the origin, its walls and its doors.

    Examples
    --------
    >>> room = Room((4.0, 2.0), (Door((0.0, -1.0), 1.0),))
    >>> room.outline()
    ((2.0, -1.0), (2.0, 1.0), (-2.0, 1.0), (-2.0, -1.0))
    >>> [(a, b) for a, b in room.walls().segments][-2:]          # the south wall, split by the door
    [((-2.0, -1.0), (-0.5, -1.0)), ((0.5, -1.0), (2.0, -1.0))]
    >>> room.walls().normals[-1]
    (0.0, -1.0)
    """

    size: Point2
    doors: tuple[Door, ...] = ()

    def outline(self) -> tuple[Point2, ...]:
        """The floor's corners, counter-clockwise (as a footprint's ``polygon``)."""
        return Footprint("box", size=self.size).polygon()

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
        """One wall of the rectangle, its door openings cut out: ``north`` (+y), ``south`` (-y), ``east`` (+x)
        or ``west`` (-x); ``north_wall`` and the others in an expression.

        >>> Room((4.0, 2.0), (Door((0.0, -1.0), 1.0),)).wall("south").segments
        (((-2.0, -1.0), (-0.5, -1.0)), ((0.5, -1.0), (2.0, -1.0)))
        """
        normal = WALL_NORMALS[side]
        walls = self.walls()
        keep = [i for i, n in enumerate(walls.normals) if abs(n[0] - normal[0]) + abs(n[1] - normal[1]) < 1e-9]
        return Walls(tuple(walls.segments[i] for i in keep), (normal,) * len(keep))


WALL_NORMALS: dict[str, Point2] = {"north": (0.0, 1.0), "south": (0.0, -1.0), "east": (1.0, 0.0), "west": (-1.0, 0.0)}


def _segment_distance(p: Point2, a: Point2, b: Point2) -> float:
    ex, ey = b[0] - a[0], b[1] - a[1]
    t = ((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / max(ex * ex + ey * ey, 1e-18)
    t = min(max(t, 0.0), 1.0)
    return math.hypot(p[0] - a[0] - t * ex, p[1] - a[1] - t * ey)
