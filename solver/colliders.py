"""Colliders: bounding circles for the coarse 2D stage, height-banded footprints for the fine 3D stage.

Both compute a penetration depth in metres per colliding pair, for a batch of states at once. In 3D
two bands collide only where their world height ranges overlap, so a sitter's legs (0-0.6 m) pass
under a table top (0.70-0.75 m) while the torso may not cross it (section 6.2.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from constraints.state import YAW, X, Y, Z
from dsl.geometry import Footprint

CIRCLE, BOX = 0, 1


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


@dataclass
class CirclePairs:
    """2D: pairs of bounding circles in the same keyframe."""

    frames: np.ndarray
    a: np.ndarray
    b: np.ndarray
    reach: np.ndarray  # sum of radii

    def subset(self, affected: set[tuple[int, int]]) -> CirclePairs:
        keep = np.array([m for m in range(len(self.frames)) if (self.frames[m], self.a[m]) in affected
                         or (self.frames[m], self.b[m]) in affected], dtype=np.intp)
        return CirclePairs(self.frames[keep], self.a[keep], self.b[keep], self.reach[keep])

    def penetration(self, state: np.ndarray) -> np.ndarray:
        """(B, P) overlap depth of each pair."""
        if len(self.frames) == 0:
            return np.zeros((state.shape[0], 0))
        pa = state[:, self.frames, self.a]
        pb = state[:, self.frames, self.b]
        d = np.hypot(pa[..., X] - pb[..., X], pa[..., Y] - pb[..., Y])
        return np.maximum(self.reach - d, 0.0)


class BandPairs:
    """3D: pairs of height bands of instances in the same keyframe, split by shape types at build time."""

    def __init__(self, frames, a, b, shape_a, shape_b):
        self.count = len(frames)
        ta = shape_a[:, 0] if len(frames) else np.zeros(0)
        tb = shape_b[:, 0] if len(frames) else np.zeros(0)
        self.parts = []
        for kind, mask in (("cc", (ta == CIRCLE) & (tb == CIRCLE)), ("bc", (ta == BOX) & (tb == CIRCLE)),
                           ("cb", (ta == CIRCLE) & (tb == BOX)), ("bb", (ta == BOX) & (tb == BOX))):
            if mask.any():
                if kind == "cb":  # put the box first
                    self.parts.append(("bc", frames[mask], b[mask], a[mask], shape_b[mask], shape_a[mask]))
                else:
                    self.parts.append((kind, frames[mask], a[mask], b[mask], shape_a[mask], shape_b[mask]))

    def __len__(self):
        return self.count

    def subset(self, affected: set[tuple[int, int]]) -> BandPairs:
        out = BandPairs.__new__(BandPairs)
        out.parts = []
        for kind, frames, a, b, sa, sb in self.parts:
            keep = np.array([m for m in range(len(frames)) if (frames[m], a[m]) in affected
                             or (frames[m], b[m]) in affected], dtype=np.intp)
            if len(keep):
                out.parts.append((kind, frames[keep], a[keep], b[keep], sa[keep], sb[keep]))
        out.count = sum(len(p[1]) for p in out.parts)
        return out

    def penetration(self, state: np.ndarray) -> np.ndarray:
        """(B, P) overlap depth of each band pair whose world height ranges overlap."""
        out = []
        for kind, frames, a, b, sa, sb in self.parts:
            pa = state[:, frames, a]
            pb = state[:, frames, b]
            za, zb = pa[..., Z], pb[..., Z]
            overlap = np.minimum(za + sa[:, 6], zb + sb[:, 6]) - np.maximum(za + sa[:, 5], zb + sb[:, 5])
            ax, ay, ac, as_ = _frame(pa, sa)
            bx, by, bc, bs = _frame(pb, sb)
            dx, dy = bx - ax, by - ay
            if kind == "cc":
                pen = sa[:, 3] + sb[:, 3] - np.sqrt(dx * dx + dy * dy)
            elif kind == "bc":
                pen = _box_circle(dx, dy, ac, as_, sa[:, 3], sa[:, 4], sb[:, 3])
            else:
                pen = _box_box(dx, dy, ac, as_, sa[:, 3], sa[:, 4], bc, bs, sb[:, 3], sb[:, 4])
            np.maximum(pen, 0.0, out=pen)
            pen[overlap <= 1e-9] = 0.0
            out.append(pen)
        if not out:
            return np.zeros((state.shape[0], 0))
        return out[0] if len(out) == 1 else np.concatenate(out, axis=1)


def _frame(pose, shape):
    """World centre (x, y) and the cosine and sine of the yaw of band footprints."""
    c, s = np.cos(pose[..., YAW]), np.sin(pose[..., YAW])
    ox, oy = shape[:, 1], shape[:, 2]
    return pose[..., X] + c * ox - s * oy, pose[..., Y] + s * ox + c * oy, c, s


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


def band_rows(category) -> list[tuple]:
    """(type, ox, oy, hx, hy, low, high) for each band of a category."""
    return [(*_band_shape(b.footprint), b.low, b.high) for b in category.bands]
