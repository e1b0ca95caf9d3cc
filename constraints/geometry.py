"""Vectorised geometry: instance shapes posed in the world, nearest points, normals, distances.

Everything works on a batch: arrays whose leading axes are ``(B, M)`` (states x constraint
instances). Points and vectors are 3D (``[..., 3]``); the planar functions use x and y only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from constraints.state import HEAD, YAW, X, Y, Z
from dsl.geometry import Anchor, Footprint

EPS = 1e-12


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


@dataclass
class PosedShape:
    """A :class:`LocalShape` placed by a batch of poses: arrays with leading axes ``(B, M)``."""

    local: LocalShape
    a: np.ndarray | None  # (B, M, K, 2)
    b: np.ndarray | None
    normals: np.ndarray | None
    centre: np.ndarray | None  # (B, M, 2)
    z: np.ndarray  # (B, M): the height of the shape in the world

    @property
    def closed(self) -> bool:
        return self.local.closed


def rotation(pose: np.ndarray):
    yaw = pose[..., YAW]
    return np.cos(yaw), np.sin(yaw)


def pose_shape(local: LocalShape, pose: np.ndarray) -> PosedShape:
    """Place a local shape with poses ``(B, M, 5)``."""
    c, s = rotation(pose)
    px, py = pose[..., X], pose[..., Y]
    z = pose[..., Z] + local.height

    def place(points):  # (K, 2) -> (B, M, K, 2)
        x = px[..., None] + c[..., None] * points[:, 0] - s[..., None] * points[:, 1]
        y = py[..., None] + s[..., None] * points[:, 0] + c[..., None] * points[:, 1]
        return np.stack([x, y], axis=-1)

    def turn(vectors):
        x = c[..., None] * vectors[:, 0] - s[..., None] * vectors[:, 1]
        y = s[..., None] * vectors[:, 0] + c[..., None] * vectors[:, 1]
        return np.stack([x, y], axis=-1)

    if local.centre is not None:
        centre = place(local.centre[None, :])[..., 0, :]
        return PosedShape(local, None, None, None, centre, z)
    return PosedShape(local, place(local.a), place(local.b), turn(local.normals), None, z)


def anchor_point(anchor: Anchor, pose: np.ndarray) -> np.ndarray:
    """World position ``(B, M, 3)`` of an anchor (head, hand, seat) of instances posed by ``pose``."""
    c, s = rotation(pose)
    ox, oy = anchor.offset
    return np.stack([pose[..., X] + c * ox - s * oy, pose[..., Y] + s * ox + c * oy,
                     pose[..., Z] + anchor.height], axis=-1)


def forward(pose: np.ndarray, head: bool = False) -> np.ndarray:
    yaw = pose[..., YAW] + (pose[..., HEAD] if head else 0.0)
    return np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=-1)


def position(pose: np.ndarray) -> np.ndarray:
    return pose[..., :3]


def _segment_nearest(shape: PosedShape, q: np.ndarray):
    """Nearest point on the segments, its squared distance and the index of its segment."""
    a, b = shape.a, shape.b
    ab = b - a
    aq = q[..., None, :] - a
    t = np.clip(np.sum(aq * ab, -1) / np.maximum(np.sum(ab * ab, -1), EPS), 0.0, 1.0)
    proj = a + t[..., None] * ab
    d2 = np.sum((q[..., None, :] - proj) ** 2, -1)
    k = np.argmin(d2, axis=-1)
    nearest = np.take_along_axis(proj, k[..., None, None], axis=-2)[..., 0, :]
    best = np.take_along_axis(d2, k[..., None], axis=-1)[..., 0]
    return nearest, best, k


def nearest(shape: PosedShape, point: np.ndarray) -> np.ndarray:
    """The boundary point of ``shape`` nearest to ``point`` (planar), at the shape's height."""
    q = point[..., :2]
    if shape.centre is not None:
        delta = q - shape.centre
        length = np.linalg.norm(delta, axis=-1, keepdims=True)
        unit = np.where(length > EPS, delta / np.maximum(length, EPS), np.array([1.0, 0.0]))
        planar = shape.centre + shape.local.radius * unit
    else:
        planar, _, _ = _segment_nearest(shape, q)
    return np.concatenate([planar, shape.z[..., None]], axis=-1)


def normal(shape: PosedShape, point: np.ndarray) -> np.ndarray:
    """Outward unit normal of the boundary at the point nearest to ``point`` (z = 0)."""
    q = point[..., :2]
    if shape.centre is not None:
        delta = q - shape.centre
        length = np.linalg.norm(delta, axis=-1, keepdims=True)
        planar = np.where(length > EPS, delta / np.maximum(length, EPS), np.array([1.0, 0.0]))
    else:
        _, _, k = _segment_nearest(shape, q)
        planar = np.take_along_axis(shape.normals, k[..., None, None], axis=-2)[..., 0, :]
    return np.concatenate([planar, np.zeros(planar.shape[:-1] + (1,))], axis=-1)


def inside(shape: PosedShape, q: np.ndarray) -> np.ndarray:
    """Whether planar points ``q`` (B, M, 2) lie inside a closed shape (crossing-number test)."""
    if shape.centre is not None:
        return np.sum((q - shape.centre) ** 2, -1) <= shape.local.radius ** 2
    a, b = shape.a, shape.b
    qx, qy = q[..., None, 0], q[..., None, 1]
    ax, ay, bx, by = a[..., 0], a[..., 1], b[..., 0], b[..., 1]
    straddles = (ay > qy) != (by > qy)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = ax + (qy - ay) * (bx - ax) / np.where(by != ay, by - ay, 1.0)
    crossings = np.sum(straddles & (qx < x_cross), axis=-1)
    return crossings % 2 == 1


def dist_to_shape(point: np.ndarray, shape: PosedShape) -> np.ndarray:
    """Planar distance from points to a shape: 0 inside a closed shape, else to its boundary."""
    q = point[..., :2]
    if shape.centre is not None:
        return np.maximum(np.linalg.norm(q - shape.centre, axis=-1) - shape.local.radius, 0.0)
    _, d2, _ = _segment_nearest(shape, q)
    d = np.sqrt(d2)
    if shape.closed:
        d = np.where(inside(shape, q), 0.0, d)
    return d


def planar_dist(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    return np.hypot(p[..., 0] - q[..., 0], p[..., 1] - q[..., 1])


def direction(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Unit planar direction from p to q (zero when they coincide)."""
    delta = q[..., :2] - p[..., :2]
    length = np.linalg.norm(delta, axis=-1, keepdims=True)
    planar = delta / np.maximum(length, EPS)
    return np.concatenate([planar, np.zeros(planar.shape[:-1] + (1,))], axis=-1)
