"""Planar vector math on batches: one ``(B, M)`` array (or a float) per coordinate.

The numpy primitives that the vectorised forms of the expression language (:mod:`dsl.signatures`)
and the shape geometry of :mod:`constraints.geometry` share: lengths, sums in place, normalising, and
placing a local point or anchor with a batch of poses. A batch of poses is anything with ``x``, ``y``
and ``z`` columns and ``cos_sin``, the cosine and sine of its yaw (:class:`constraints.geometry.Poses`).

>>> import numpy as np
>>> planar_length(np.array([3.0]), np.array([4.0]))
array([5.])
>>> direction_xy(0.0, 0.0, 0.0, 0.0)          # points that coincide: no direction
(0.0, 0.0)
"""

from __future__ import annotations

import numpy as np

from dsl.geometry import Anchor

EPS = 1e-12  # lengths at or below this count as zero when normalising


def planar_length(dx, dy):
    """``sqrt(dx^2 + dy^2)`` (no overflow guard: coordinates are metres)."""
    out = dx * dx
    out += dy * dy
    return np.sqrt(out, out=out) if isinstance(out, np.ndarray) else np.sqrt(out)


def accumulate(total, term):
    """``total + term``, in place where ``total`` is an array of the result's shape (it must be a temporary)."""
    if total is None:
        return term
    if isinstance(total, np.ndarray) and np.shape(term) == total.shape:
        return np.add(total, term, out=total)
    return total + term


def normalised(components, length):
    """Each component divided by ``length``, and 0 where ``length <= EPS``: a direction between
    points that coincide (up to rounding) is zero, not the rounding noise scaled up."""
    if not isinstance(length, np.ndarray):
        return tuple(x / length if length > EPS else 0.0 * x for x in components)
    far = length > EPS
    safe = np.maximum(length, EPS)
    out = []
    for x in components:
        if isinstance(x, float) and x == 0.0:
            out.append(0.0)
            continue
        x = x / safe
        x *= far
        out.append(x)
    return tuple(out)


def direction_xy(px, py, qx, qy):
    """``(q - p) / |q - p|`` in the plane, one array per coordinate; zero where ``|q - p| <= EPS``."""
    dx, dy = qx - px, qy - py
    return normalised((dx, dy), planar_length(dx, dy))


def to_world(poses, local_x: float, local_y: float):
    """A constant local point (+x forward, +y left) of every posed instance, in the world plane."""
    if local_x == 0.0 and local_y == 0.0:  # the pose's own position: no rotation needed
        return poses.x, poses.y
    c, s = poses.cos_sin
    x, y = poses.x, poses.y
    if local_x:
        x = x + c * local_x
        y = y + s * local_x
    if local_y:
        x = x - s * local_y
        y = y + c * local_y
    return x, y


def anchor_xyz(anchor: Anchor, poses):
    """World position of an anchor (head, hand, seat), one array per coordinate."""
    x, y = to_world(poses, *anchor.offset)
    return x, y, poses.z + anchor.height
