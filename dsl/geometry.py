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
    """A top surface at ``height`` that items can rest on."""

    name: str
    height: float
    footprint: Footprint
    shares: bool = False  # what rests on or in it may overlap (ingredients mixing in a bowl)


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
