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
        out = [np.zeros((state.shape[0], 0))]
        for kind, frames, a, b, sa, sb in self.parts:
            pa = state[:, frames, a]
            pb = state[:, frames, b]
            za, zb = pa[..., Z], pb[..., Z]
            vertical = (np.minimum(za + sa[:, 6], zb + sb[:, 6]) - np.maximum(za + sa[:, 5], zb + sb[:, 5])) > 1e-9
            ca, ua, va = _frame(pa, sa)
            cb, ub, vb = _frame(pb, sb)
            if kind == "cc":
                pen = np.maximum(sa[:, 3] + sb[:, 3] - np.linalg.norm(ca - cb, axis=-1), 0.0)
            elif kind == "bc":
                pen = _box_circle(ca, ua, va, sa[:, 3], sa[:, 4], cb, sb[:, 3])
            else:
                pen = _box_box(ca, ua, va, sa[:, 3], sa[:, 4], cb, ub, vb, sb[:, 3], sb[:, 4])
            out.append(np.where(vertical, pen, 0.0))
        return np.concatenate(out, axis=1)


def _frame(pose, shape):
    """World centre and axes of band footprints."""
    c, s = np.cos(pose[..., YAW]), np.sin(pose[..., YAW])
    ox, oy = shape[:, 1], shape[:, 2]
    centre = np.stack([pose[..., X] + c * ox - s * oy, pose[..., Y] + s * ox + c * oy], axis=-1)
    u = np.stack([c, s], axis=-1)
    v = np.stack([-s, c], axis=-1)
    return centre, u, v


def _box_circle(bc, bu, bv, hx, hy, cc, r):
    delta = cc - bc
    lx = np.abs(np.sum(delta * bu, -1)) - hx
    ly = np.abs(np.sum(delta * bv, -1)) - hy
    outside = np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))
    inside = np.minimum(np.maximum(lx, ly), 0.0)
    return np.maximum(r - (outside + inside), 0.0)


def _box_box(c1, u1, v1, hx1, hy1, c2, u2, v2, hx2, hy2):
    """Separating-axis test: the smallest overlap over the four candidate axes (0 if separated)."""
    delta = c2 - c1
    overlap = None
    for axis in (u1, v1, u2, v2):
        r1 = hx1 * np.abs(np.sum(axis * u1, -1)) + hy1 * np.abs(np.sum(axis * v1, -1))
        r2 = hx2 * np.abs(np.sum(axis * u2, -1)) + hy2 * np.abs(np.sum(axis * v2, -1))
        gap = r1 + r2 - np.abs(np.sum(axis * delta, -1))
        overlap = gap if overlap is None else np.minimum(overlap, gap)
    return np.maximum(overlap, 0.0)


def band_rows(category) -> list[tuple]:
    """(type, ox, oy, hx, hy, low, high) for each band of a category."""
    return [(*_band_shape(b.footprint), b.low, b.high) for b in category.bands]
