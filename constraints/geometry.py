"""Vectorised geometry: instance shapes posed in the world, nearest points, normals, distances.

Everything works on a batch: arrays whose leading axes are ``(B, M)`` (states x constraint
instances). Points and vectors are 3D (``[..., 3]``); the planar functions use x and y only.

Two layers. The public functions (:func:`nearest`, :func:`normal`, :func:`dist_to_shape`, ...)
take and return arrays with a trailing coordinate axis. Under them, the ``*_xy`` functions work on
one ``(B, M)`` array per coordinate, which is what the compiled cost closures use: a coordinate
column is contiguous, so every numpy operation streams, and nothing is stacked or gathered twice.
Poses come in as :class:`Poses`, which computes each column and each cosine and sine once, on first
use. Polygon and polyline queries run in the shape's local frame, where the segments are constants
(one loop step per segment, with the arithmetic of axis-aligned segments left out), so a posed
shape's vertices are never computed at all.

The shape-free planar math (:func:`~dsl.planar.planar_length`, :func:`~dsl.planar.to_world`,
:func:`~dsl.planar.anchor_xyz`, ...) lives in :mod:`dsl.planar`, shared with the language's vectorised
forms, and is imported here. Those forms reach a shape only through :meth:`LocalShape.posed` and the
:class:`PosedShape` queries ``distance_xy``, ``nearest_xy``, ``normal_xy`` and ``z``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dsl.geometry import Anchor, Footprint
from dsl.planar import EPS, accumulate, anchor_xyz, direction_xy, planar_length, to_world
from snippet.state import HEAD, YAW, X, Y, Z

# Squared distances (m^2) this close to the smallest count as a tie: the nearest point is the first tied
# segment's (at a polygon's corner both reach the same point), the normal the tied segments' bisector
# where it is not the direction from the nearest point (see normal_xy), so rounding decides neither.
TIE = 1e-12
# A point is beyond a segment's outer side when its offset from the nearest point makes more than this
# cosine with the outward normal: on the side's own line (a tie inside a corner) rounding decides nothing.
SIDE = 1e-9


class lazy:  # noqa: N801 - a decorator, named as functools.cached_property is
    """A property computed on first use and kept in the instance's ``__dict__``: :func:`functools.cached_property`
    without the lock Python 3.11 takes at each first use (a pose batch's columns and turns are first read about
    700,000 times in a large solve, each on a new batch: the lock cost about 2% of it)."""

    def __init__(self, function):
        self.function, self.__doc__ = function, function.__doc__

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, instance, owner=None):
        if instance is None:
            return self
        value = instance.__dict__[self.name] = self.function(instance)
        return value


@dataclass(frozen=True)
class Segment:
    """One segment of a local shape: start ``a``, direction ``e = b - a``, outward unit normal ``n``."""

    ax: float
    ay: float
    bx: float
    by: float
    ex: float
    ey: float
    inverse_length2: float  # 1 / max(|e|^2, EPS)
    nx: float
    ny: float


@dataclass(frozen=True)
class LocalShape:
    """A shape in its owner's local frame: segments (closed polygon or open polyline) or a circle."""

    closed: bool
    height: float
    a: np.ndarray | None = None  # (K, 2) segment starts
    b: np.ndarray | None = None  # (K, 2) segment ends
    normals: np.ndarray | None = None  # (K, 2) outward unit normals
    centre: np.ndarray | None = None  # (2,) for a circle
    radius: float = 0.0

    @classmethod
    def from_footprint(cls, footprint: Footprint, height: float = 0.0) -> LocalShape:
        polygon = footprint.polygon()
        if polygon is None:
            return cls(True, height, centre=np.asarray(footprint.offset, float), radius=footprint.radius)
        a = np.asarray(polygon, float)
        b = np.roll(a, -1, axis=0)
        edge = b - a
        # counter-clockwise polygon: the outward normal is the edge turned clockwise
        normals = np.stack([edge[:, 1], -edge[:, 0]], axis=1)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        return cls(True, height, a, b, normals)

    @classmethod
    def from_segments(cls, segments, normals, height: float = 0.0) -> LocalShape:
        """Separate segments with their outward normals, as given (the room's walls)."""
        pts = np.asarray(segments, float).reshape(-1, 2, 2)
        return cls(False, height, pts[:, 0].copy(), pts[:, 1].copy(), np.asarray(normals, float).reshape(-1, 2))

    @classmethod
    def from_polyline(cls, points, inside: tuple[float, float], height: float = 0.0) -> LocalShape:
        """An open polyline (a named side); normals point away from ``inside`` (the footprint centre)."""
        pts = np.asarray(points, float)
        a, b = pts[:-1], pts[1:]
        edge = b - a
        normals = np.stack([edge[:, 1], -edge[:, 0]], axis=1)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), EPS)
        mid = (a + b) / 2 - np.asarray(inside, float)
        flip = np.sum(normals * mid, axis=1) < 0
        normals[flip] *= -1
        return cls(False, height, a, b, normals)

    @lazy
    def segments(self) -> tuple[Segment, ...]:
        """The segments as plain floats, for the per-segment loops of the ``*_xy`` functions."""
        if self.a is None:
            return ()
        out = []
        for (ax, ay), (bx, by), (nx, ny) in zip(self.a.tolist(), self.b.tolist(), self.normals.tolist(), strict=True):
            ex, ey = bx - ax, by - ay
            out.append(Segment(ax, ay, bx, by, ex, ey, 1.0 / max(ex * ex + ey * ey, EPS), nx, ny))
        return tuple(out)

    @lazy
    def centre_xy(self) -> tuple[float, float]:
        return float(self.centre[0]), float(self.centre[1])

    @lazy
    def rectangle(self) -> tuple[float, float, float, float] | None:
        """(centre x, centre y, half x, half y) when the shape is a closed rectangle along its local axes
        (every box footprint and top), else None: the shortcut of :func:`overhang_xy`."""
        if not self.closed or self.a is None or len(self.a) != 4:
            return None
        if not all(s.ex == 0.0 or s.ey == 0.0 for s in self.segments):
            return None
        lo, hi = self.a.min(axis=0), self.a.max(axis=0)
        return float((lo[0] + hi[0]) / 2), float((lo[1] + hi[1]) / 2), float((hi[0] - lo[0]) / 2), \
            float((hi[1] - lo[1]) / 2)

    @lazy
    def reflex(self) -> tuple[tuple[float, float], ...]:
        """The corners of a closed polygon that turn inwards (an L's inner corner), in the local frame: where
        a shape with every vertex inside may still reach out between two of them (see :func:`overhang_xy`)."""
        if not self.closed or self.a is None:
            return ()
        a = self.a
        before, after = a - np.roll(a, 1, axis=0), np.roll(a, -1, axis=0) - a
        turn = before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0]  # counter-clockwise: < 0 turns inwards
        return tuple(map(tuple, a[turn < -EPS].tolist()))

    def posed(self, poses: Poses) -> PosedShape:
        """This shape placed by a batch of its owner's poses."""
        return PosedShape(self, poses)


class Poses:
    """The poses of a batch of instances, one ``(B, M)`` array per column, each computed on first use.

    Subclasses say where a column comes from (:meth:`column`); :class:`ArrayPoses` reads it from a
    ``(B, M, 5)`` array.
    """

    def column(self, k: int) -> np.ndarray:
        raise NotImplementedError

    @lazy
    def x(self) -> np.ndarray:
        return self.column(X)

    @lazy
    def y(self) -> np.ndarray:
        return self.column(Y)

    @lazy
    def z(self) -> np.ndarray:
        return self.column(Z)

    @lazy
    def yaw(self) -> np.ndarray:
        return self.column(YAW)

    @lazy
    def head(self) -> np.ndarray:
        return self.column(HEAD)

    @lazy
    def cos_sin(self) -> tuple[np.ndarray, np.ndarray]:
        """Cosine and sine of the body (or object) yaw."""
        return np.cos(self.yaw), np.sin(self.yaw)

    @lazy
    def head_cos_sin(self) -> tuple[np.ndarray, np.ndarray]:
        """Cosine and sine of the head's world yaw (body yaw plus head yaw)."""
        yaw = self.yaw + self.head
        return np.cos(yaw), np.sin(yaw)


class StillPoses(Poses):
    """The one pose of what never moves, the room's floor and walls: the origin, facing +x. Its columns are
    0-d arrays, which broadcast against any batch."""

    def column(self, k: int) -> np.ndarray:
        return np.zeros(())

    @lazy
    def cos_sin(self) -> tuple[np.ndarray, np.ndarray]:
        return np.ones(()), np.zeros(())


STILL = StillPoses()


class ArrayPoses(Poses):
    """:class:`Poses` read from an array ``(..., 5)``."""

    def __init__(self, pose: np.ndarray):
        self.pose = np.asarray(pose, dtype=float)

    def column(self, k: int) -> np.ndarray:
        return self.pose[..., k]


class PosedShape:
    """A :class:`LocalShape` placed by a batch of its owner's poses.

    The queries work in the local frame and need only the owner's pose; the world coordinates of the
    vertices (``a``, ``b``, ``normals``: ``(B, M, K, 2)``; ``centre``: ``(B, M, 2)``) are computed
    only when asked for.
    """

    def __init__(self, local: LocalShape, poses: Poses):
        self.local = local
        self.poses = poses

    @property
    def closed(self) -> bool:
        return self.local.closed

    @lazy
    def z(self) -> np.ndarray:
        """The height of the shape in the world: ``(B, M)``."""
        return self.poses.z + self.local.height if self.local.height else self.poses.z

    @lazy
    def centre_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """A circle's centre in the world, one array per coordinate."""
        ox, oy = self.local.centre_xy
        return to_world(self.poses, ox, oy)

    # -- the queries the language's vectorised forms ask of a shape (dsl.signatures) ---------------------

    def distance_xy(self, qx, qy):
        """See :func:`distance_xy`."""
        return distance_xy(self, qx, qy)

    def nearest_xy(self, qx, qy):
        """See :func:`nearest_xy`."""
        return nearest_xy(self, qx, qy)

    def normal_xy(self, qx, qy):
        """See :func:`normal_xy`."""
        return normal_xy(self, qx, qy)

    def overhang_xy(self, inner: PosedShape):
        """See :func:`overhang_xy`: how far ``inner`` reaches outside this shape."""
        return overhang_xy(self, inner)

    def shape_distance_xy(self, other: PosedShape):
        """See :func:`shape_distance_xy`: the planar distance between ``other`` and this shape."""
        return shape_distance_xy(other, self)

    # -- world coordinates, for callers that want the posed vertices themselves --------------------------

    def _place(self, points: np.ndarray, translate: bool) -> np.ndarray:
        c, s = self.poses.cos_sin
        c, s = c[..., None], s[..., None]
        x = c * points[:, 0] - s * points[:, 1]
        y = s * points[:, 0] + c * points[:, 1]
        if translate:
            x += self.poses.x[..., None]
            y += self.poses.y[..., None]
        return np.stack([x, y], axis=-1)

    @lazy
    def a(self) -> np.ndarray | None:
        return None if self.local.a is None else self._place(self.local.a, True)

    @lazy
    def b(self) -> np.ndarray | None:
        return None if self.local.b is None else self._place(self.local.b, True)

    @lazy
    def normals(self) -> np.ndarray | None:
        return None if self.local.normals is None else self._place(self.local.normals, False)

    @lazy
    def centre(self) -> np.ndarray | None:
        if self.local.centre is None:
            return None
        return np.stack(np.broadcast_arrays(*self.centre_xy), axis=-1)


# -- poses ------------------------------------------------------------------------------------------------


def to_local(poses: Poses, qx, qy) -> tuple[np.ndarray, np.ndarray]:
    """World points ``(qx, qy)`` in the local frames of the posed instances."""
    c, s = poses.cos_sin
    dx = qx - poses.x
    dy = qy - poses.y
    lx = c * dx
    lx += s * dy
    ly = c * dy
    ly -= s * dx
    return lx, ly


def rotate(poses: Poses, local_x, local_y) -> tuple[np.ndarray, np.ndarray]:
    """Local vectors turned into the world by the instances' yaws."""
    c, s = poses.cos_sin
    x = c * local_x
    x -= s * local_y
    y = s * local_x
    y += c * local_y
    return x, y


def rotation(pose: np.ndarray):
    yaw = pose[..., YAW]
    return np.cos(yaw), np.sin(yaw)


def pose_shape(local: LocalShape, pose: np.ndarray | Poses) -> PosedShape:
    """Place a local shape with poses ``(B, M, 5)`` (or :class:`Poses`)."""
    return PosedShape(local, pose if isinstance(pose, Poses) else ArrayPoses(pose))


def anchor_point(anchor: Anchor, pose: np.ndarray) -> np.ndarray:
    """World position ``(B, M, 3)`` of an anchor (head, hand, seat) of instances posed by ``pose``."""
    return _stack(anchor_xyz(anchor, ArrayPoses(pose)))


def forward(pose: np.ndarray, head: bool = False) -> np.ndarray:
    yaw = pose[..., YAW] + (pose[..., HEAD] if head else 0.0)
    return np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=-1)


def position(pose: np.ndarray) -> np.ndarray:
    return pose[..., :3]


def _stack(components) -> np.ndarray:
    return np.stack(np.broadcast_arrays(*components), axis=-1)


# -- shapes, one array per coordinate ----------------------------------------------------------------------


def _segment_residuals(local: LocalShape, lx, ly):
    """Per segment, in the local frame: squared distance from q to the segment and ``q - nearest``."""
    out = []
    for seg in local.segments:
        dx = lx - seg.ax if seg.ax else lx
        dy = ly - seg.ay if seg.ay else ly
        if seg.ey == 0.0:
            t = dx * (seg.ex * seg.inverse_length2)
        elif seg.ex == 0.0:
            t = dy * (seg.ey * seg.inverse_length2)
        else:
            t = dx * (seg.ex * seg.inverse_length2)
            t += dy * (seg.ey * seg.inverse_length2)
        np.clip(t, 0.0, 1.0, out=t)
        rx = dx - t * seg.ex if seg.ex else dx
        ry = dy - t * seg.ey if seg.ey else dy
        d2 = rx * rx
        d2 += ry * ry
        out.append((d2, rx, ry))
    return out


def _smallest(arrays):
    best = np.minimum(arrays[0], arrays[1]) if len(arrays) > 1 else arrays[0].copy()
    for array in arrays[2:]:
        np.minimum(best, array, out=best)
    return best


def _first_nearest(residuals):
    """0/1 weights, one per segment, marking the nearest segment (ties: the first, see :data:`TIE`)."""
    d2s = [d2 for d2, _, _ in residuals]
    if len(d2s) == 1:
        return [1.0]
    threshold = _smallest(d2s)
    threshold += TIE
    weights = []
    remaining = None  # not yet taken by an earlier segment
    for d2 in d2s[:-1]:
        within = d2 <= threshold
        take = within if remaining is None else within & remaining
        remaining = ~within if remaining is None else remaining & ~within
        weights.append(take.astype(float))
    weights.append(remaining.astype(float))
    return weights


def _weighted(weights, values):
    """``sum_k weights[k] * values[k]`` skipping constant zeros."""
    total = None
    for weight, value in zip(weights, values, strict=True):
        if isinstance(value, float) and value == 0.0:
            continue
        total = accumulate(total, weight * value)
    return 0.0 if total is None else total


def _circle_unit(shape: PosedShape, qx, qy):
    """Unit direction from a circle's centre to q: world +x where q is at the centre."""
    cx, cy = shape.centre_xy
    dx, dy = qx - cx, qy - cy
    length = planar_length(dx, dy)
    at_centre = length <= EPS
    np.maximum(length, EPS, out=length)
    ux, uy = dx / length, dy / length
    if np.any(at_centre):
        ux, uy = np.where(at_centre, 1.0, ux), np.where(at_centre, 0.0, uy)
    return ux, uy, length


def nearest_xy(shape: PosedShape, qx, qy):
    """The boundary point nearest to ``(qx, qy)``, in the plane (see :func:`nearest`)."""
    if shape.local.centre is not None:
        ux, uy, _ = _circle_unit(shape, qx, qy)
        cx, cy = shape.centre_xy
        return cx + shape.local.radius * ux, cy + shape.local.radius * uy
    residuals = _segment_residuals(shape.local, *to_local(shape.poses, qx, qy))
    weights = _first_nearest(residuals)
    rx = _weighted(weights, [r for _, r, _ in residuals])
    ry = _weighted(weights, [r for _, _, r in residuals])
    wx, wy = rotate(shape.poses, rx, ry)  # q - nearest, in the world
    return qx - wx, qy - wy


def _tied_nearest(residuals):
    """0/1 weights marking every segment within :data:`TIE` of the nearest (two at a corner)."""
    d2s = [d2 for d2, _, _ in residuals]
    if len(d2s) == 1:
        return [1.0]
    threshold = _smallest(d2s)
    threshold += TIE
    return [(d2 <= threshold).astype(float) for d2 in d2s]


def normal_xy(shape: PosedShape, qx, qy):
    """The outward unit normal at the boundary point nearest to ``(qx, qy)`` (see :func:`normal`).

    Off a segment's outer side, it is the unit direction from the nearest boundary point to q: the
    segment's normal where that point lies inside the segment, and at a corner a direction that turns
    continuously from one side's normal to the other's (the bisector on the diagonal), so that the
    nearest corner is faced, not the first of its two sides. On the inner side (inside a footprint,
    behind a named side) and on the boundary itself, it is the normal of the nearest segment; where
    two segments are equally near, their normals' bisector.
    """
    if shape.local.centre is not None:
        ux, uy, _ = _circle_unit(shape, qx, qy)
        return ux, uy
    residuals = _segment_residuals(shape.local, *to_local(shape.poses, qx, qy))
    segments = shape.local.segments
    first = _first_nearest(residuals)
    tied = _tied_nearest(residuals)
    nx = _weighted(tied, [s.nx for s in segments])
    ny = _weighted(tied, [s.ny for s in segments])
    length = planar_length(nx, ny)
    if len(segments) > 1:  # opposite normals cancel (a sliver): the first nearest segment's then
        cancel = length <= EPS
        if np.any(cancel):
            nx = np.where(cancel, _weighted(first, [s.nx for s in segments]), nx)
            ny = np.where(cancel, _weighted(first, [s.ny for s in segments]), ny)
            length = np.where(cancel, 1.0, length)
        nx, ny = nx / length, ny / length
    rx = _weighted(first, [r for _, r, _ in residuals])  # q - nearest, local
    ry = _weighted(first, [r for _, _, r in residuals])
    distance = planar_length(rx, ry)
    # beyond a corner: clearly on the outer side (not by rounding), and off the normal's line (in front of a
    # segment the offset is its normal, exactly)
    scale = SIDE * distance
    corner = rx * nx + ry * ny > scale
    corner &= np.abs(rx * ny - ry * nx) > scale
    corner &= distance > EPS
    if np.any(corner):
        safe = np.maximum(distance, EPS)
        nx = np.where(corner, rx / safe, nx)
        ny = np.where(corner, ry / safe, ny)
    return rotate(shape.poses, nx, ny)


def _inside_local(local: LocalShape, lx, ly):
    """Even-odd crossing test of local points against a closed local polygon."""
    odd = None
    for seg in local.segments:
        if seg.ay == seg.by:  # a horizontal segment never straddles the ray
            continue
        low, high = min(seg.ay, seg.by), max(seg.ay, seg.by)
        straddles = ly >= low
        straddles &= ly < high
        if seg.ex == 0.0:
            left = lx < seg.ax
        else:
            x_cross = ly - seg.ay
            x_cross *= seg.ex / seg.ey
            x_cross += seg.ax
            left = lx < x_cross
        straddles &= left
        odd = straddles if odd is None else np.logical_xor(odd, straddles, out=odd)
    return np.zeros(np.shape(lx), dtype=bool) if odd is None else odd


def signed_distance_xy(shape: PosedShape, qx, qy):
    """Planar distance from ``(qx, qy)`` to the shape's boundary, negative inside a closed shape."""
    if shape.local.centre is not None:
        cx, cy = shape.centre_xy
        d = planar_length(qx - cx, qy - cy)
        d -= shape.local.radius
        return d
    lx, ly = to_local(shape.poses, qx, qy)
    d = np.sqrt(_smallest([d2 for d2, _, _ in _segment_residuals(shape.local, lx, ly)]))
    if shape.closed:
        d = np.where(_inside_local(shape.local, lx, ly), -d, d)
    return d


def overhang_xy(outer: PosedShape, inner: PosedShape):
    """How far the shape ``inner`` reaches outside the closed shape ``outer``, in the plane: 0 when it
    lies wholly inside, else the largest distance from a point of ``inner`` to ``outer``.

    A circle reaches its radius beyond its centre's signed distance to the boundary; a polygon (or
    polyline) as far as its farthest vertex. Exact for a convex ``outer`` (every box and circle). A
    non-convex one (a room's L-shaped outline) has corners that turn inwards, and a closed polygon with every
    vertex inside may still reach out between two of them, round such a corner: then it reaches out at
    least as far as that corner lies inside it (its depth, from the polygon's nearest edge), which counts
    too: 0 then means inside, unless an edge of the polygon spans a notch narrower than itself and encloses
    none of its corners.
    Against an open shape (a named side) every point counts as outside.
    """
    local = inner.local
    box = outer.local.rectangle
    if local.centre is not None:
        cx, cy = inner.centre_xy
        if outer.local.centre is not None:
            ox, oy = outer.centre_xy
            d = planar_length(cx - ox, cy - oy)
            d += local.radius - outer.local.radius
        elif box is not None:  # the signed distance to a rectangle, in its frame
            gx, gy = _rectangle_gaps(outer, box, cx, cy)
            d = planar_length(np.maximum(gx, 0.0), np.maximum(gy, 0.0))
            d += np.minimum(np.maximum(gx, gy), 0.0)
            d += local.radius
        else:
            d = signed_distance_xy(outer, cx, cy) + local.radius
        return np.maximum(d, 0.0)
    vertices = local.a.tolist() + ([] if local.closed else [local.b[-1].tolist()])
    worst = None
    for px, py in vertices:
        qx, qy = to_world(inner.poses, px, py)
        if box is not None:
            gx, gy = _rectangle_gaps(outer, box, qx, qy)
            d = planar_length(np.maximum(gx, 0.0), np.maximum(gy, 0.0))
        else:
            d = distance_xy(outer, qx, qy)
        worst = d if worst is None else np.maximum(worst, d)
    if local.closed and outer.local.reflex:  # an inward corner of the outer shape inside the inner one
        for px, py in outer.local.reflex:
            qx, qy = to_world(outer.poses, px, py)
            worst = np.maximum(worst, -signed_distance_xy(inner, qx, qy))
    return worst


def _vertices(local: LocalShape) -> list[tuple[float, float]]:
    """Every segment end of a polygon or polyline (the walls' pieces apart), in its local frame."""
    points = local.a.tolist() + ([] if local.closed else local.b.tolist())
    return list(dict.fromkeys(map(tuple, points)))


def shape_distance_xy(first: PosedShape, second: PosedShape):
    """The planar distance between two shapes: 0 where they touch, cross or one lies in the other (a closed
    one), else the shortest distance between their boundaries.

    Circles reach their radius beyond their centres. Between two polygons (or polylines) the shortest
    distance is from a vertex of one to the other, unless two segments cross, which gives 0.
    """
    for shape, other in ((first, second), (second, first)):
        if shape.local.centre is not None:
            cx, cy = shape.centre_xy
            if other.local.centre is not None:
                ox, oy = other.centre_xy
                d = planar_length(cx - ox, cy - oy) - (shape.local.radius + other.local.radius)
            else:
                d = distance_xy(other, cx, cy) - shape.local.radius
            return np.maximum(d, 0.0)
    best = None
    for shape, other in ((first, second), (second, first)):
        for px, py in _vertices(shape.local):
            d = distance_xy(other, *to_world(shape.poses, px, py))
            best = d if best is None else np.minimum(best, d)
    # two segments that cross properly (no end of one on the other: that one's distance is 0 already)
    pa, pb = first.a[..., :, None, :], first.b[..., :, None, :]
    qa, qb = second.a[..., None, :, :], second.b[..., None, :, :]

    def cross(o, p, q):
        return (p[..., 0] - o[..., 0]) * (q[..., 1] - o[..., 1]) - (p[..., 1] - o[..., 1]) * (q[..., 0] - o[..., 0])

    crossing = (cross(qa, qb, pa) * cross(qa, qb, pb) < 0) & (cross(pa, pb, qa) * cross(pa, pb, qb) < 0)
    return np.where(crossing.any(axis=(-2, -1)), 0.0, best)


def _rectangle_gaps(shape: PosedShape, box, qx, qy):
    """How far points lie beyond a rectangle's sides along its local x and y (negative inside)."""
    lx, ly = to_local(shape.poses, qx, qy)
    cx, cy, hx, hy = box
    return np.abs(lx - cx) - hx, np.abs(ly - cy) - hy


def distance_xy(shape: PosedShape, qx, qy):
    """Planar distance from ``(qx, qy)`` to a shape: 0 inside a closed shape (see :func:`dist_to_shape`)."""
    if shape.local.centre is not None:
        cx, cy = shape.centre_xy
        d = planar_length(qx - cx, qy - cy)
        d -= shape.local.radius
        return np.maximum(d, 0.0, out=d) if isinstance(d, np.ndarray) else max(d, 0.0)
    lx, ly = to_local(shape.poses, qx, qy)
    d = np.sqrt(_smallest([d2 for d2, _, _ in _segment_residuals(shape.local, lx, ly)]))
    if shape.closed:
        d *= ~_inside_local(shape.local, lx, ly)
    return d


def boundary_distance_xy(shape: PosedShape, qx, qy):
    """Planar distance from ``(qx, qy)`` to the shape's boundary, inside or not: ``dist(q, nearest(S, q))``."""
    if shape.local.centre is not None:
        cx, cy = shape.centre_xy
        length = planar_length(qx - cx, qy - cy)
        # at the centre, the nearest point is the one towards +x, a radius away
        length -= shape.local.radius
        return np.abs(length, out=length) if isinstance(length, np.ndarray) else abs(length)
    residuals = _segment_residuals(shape.local, *to_local(shape.poses, qx, qy))
    best = _smallest([d2 for d2, _, _ in residuals])
    return np.sqrt(best, out=best)


# -- the public, trailing-axis functions --------------------------------------------------------------------


def nearest(shape: PosedShape, point: np.ndarray) -> np.ndarray:
    """The boundary point of ``shape`` nearest to ``point`` (planar), at the shape's height."""
    x, y = nearest_xy(shape, point[..., 0], point[..., 1])
    return _stack((x, y, shape.z))


def normal(shape: PosedShape, point: np.ndarray) -> np.ndarray:
    """Outward unit normal of the boundary at the point nearest to ``point`` (z = 0)."""
    x, y = normal_xy(shape, point[..., 0], point[..., 1])
    return _stack((x, y, 0.0))


def inside(shape: PosedShape, q: np.ndarray) -> np.ndarray:
    """Whether planar points ``q`` (B, M, 2) lie inside a closed shape (crossing-number test)."""
    if shape.local.centre is not None:
        cx, cy = shape.centre_xy
        dx, dy = q[..., 0] - cx, q[..., 1] - cy
        return dx * dx + dy * dy <= shape.local.radius ** 2
    return _inside_local(shape.local, *to_local(shape.poses, q[..., 0], q[..., 1]))


def dist_to_shape(point: np.ndarray, shape: PosedShape) -> np.ndarray:
    """Planar distance from points to a shape: 0 inside a closed shape, else to its boundary."""
    return distance_xy(shape, point[..., 0], point[..., 1])


def direction(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Unit planar direction from p to q (zero when they coincide, to within ``EPS``)."""
    return _stack(direction_xy(p[..., 0], p[..., 1], q[..., 0], q[..., 1]) + (0.0,))
