"""Biovision Hierarchy (``.bvh``) export: one file per character, for motion-capture and retargeting tools.

A character's :class:`app.export.skeleton.Motion` becomes one BVH file:

* **HIERARCHY**: the character's :class:`~app.export.skeleton.Rig`, bone for bone, named as the rig names them
  (the VRM / Unity humanoid names: ``hips``, ``leftUpperArm`` ...). ``OFFSET`` is each bone's rest offset from its
  parent, in **centimetres** (the unit motion-capture tools and retargeters such as MotionBuilder expect; Blender's
  BVH importer takes them at scale 0.01), in BVH's **y-up** frame: the project's ``(x, y, z)`` (z up, +x forward,
  +y left) is written ``(x, z, -y)``, so a character faces +X, up is +Y and its left is -Z. The rest pose is the
  rig's (standing, arms out sideways: a T-pose), every joint's axes aligned with the world's at rest, so a zero
  rotation on every channel is the rest pose. The root's ``OFFSET`` is ``0 0 0``: its position channels carry the
  hips' world position itself (as CMU's and most capture files do), so every reader places the root the same way.
  A bone without children ends in an ``End Site`` half its own length on from it.
* **Channels**: the root ``Xposition Yposition Zposition Zrotation Xrotation Yrotation``, every other joint
  ``Zrotation Xrotation Yrotation``, in degrees. The rotation of a joint is ``Rz · Rx · Ry`` (the channels'
  order, each about the joint's parent-aligned axis; intrinsic Z, then X, then Y), the common ZXY order, whose
  only singular pose is a 90° roll about the forward axis, which the postures never reach. Each channel is
  unwrapped over time (no 360° jumps between frames), so a tool that interpolates the channels turns the short way.
* **MOTION**: one frame per sample of the motion at its fixed rate (``Frame Time`` ``1 / fps``): the
  animation's own samples where they are evenly spaced (``animate``'s 20 per second), else resampled at
  ``fps`` (positions linearly, rotations by slerp). BVH has no visibility: a character absent for part of the
  snippet keeps the pose it will have (or had) there (:func:`app.export.gltf.fill_hidden`).

The text is deterministic: same motion, same bytes (fixed precision, ``\\n`` line ends).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

CENTIMETRES = 100.0  # BVH units per metre
ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
JOINT_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")
EULER_ORDER = "ZXY"  # scipy's intrinsic order: R = Rz @ Rx @ Ry, the channels' order
END_SITE_FRACTION = 0.5  # an End Site lies this fraction of its bone's own offset beyond it
DIGITS = 5


def to_y_up(points: np.ndarray) -> np.ndarray:
    """The project's z-up ``(x, y, z)`` as BVH's y-up ``(x, z, -y)`` (a proper rotation: handedness survives).

    >>> to_y_up(np.array([1.0, 2.0, 3.0])).tolist()
    [1.0, 3.0, -2.0]
    """
    points = np.asarray(points, dtype=float)
    return np.stack([points[..., 0], points[..., 2], -points[..., 1]], axis=-1)


def quaternions_to_y_up(quats: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(x, y, z, w)`` of the z-up frame as the same turns in the y-up frame: the axis is
    mapped as a point is (:func:`to_y_up`), the angle stays.

    >>> quaternions_to_y_up(np.array([0.0, 0.0, math.sin(0.5), math.cos(0.5)])).round(6).tolist()  # yaw: about +Y
    [0.0, 0.479426, -0.0, 0.877583]
    """
    quats = np.asarray(quats, dtype=float)
    return np.concatenate([to_y_up(quats[..., :3]), quats[..., 3:]], axis=-1)


def _children(parents) -> list[list[int]]:
    children = [[] for _ in parents]
    for j, p in enumerate(parents):
        if p >= 0:
            children[p].append(j)
    return children


def evenly_sampled(times: np.ndarray, fps: float | None = None) -> tuple[np.ndarray, float]:
    """The frame times of the BVH and its rate: ``times`` themselves where they are evenly spaced from 0 (and
    ``fps`` is not given or is their rate), else every ``1 / fps`` seconds over the same span (``fps`` default:
    the rate of the samples' median spacing).

    >>> evenly_sampled(np.array([0.0, 0.05, 0.1]))[1]
    20.0
    >>> evenly_sampled(np.array([0.0, 0.1, 0.25]), fps=10)[0].tolist()
    [0.0, 0.1, 0.2]
    """
    times = np.asarray(times, dtype=float)
    if len(times) < 2:
        return times.copy(), float(fps or 30.0)
    steps = np.diff(times)
    if np.any(steps <= 0):
        raise ValueError("sample times must be strictly increasing")
    rate = float(fps) if fps else 1.0 / float(np.median(steps))
    even = abs(times[0]) < 1e-9 and np.allclose(steps, 1.0 / rate, rtol=0, atol=1e-6)
    if even:
        return times.copy(), rate
    count = int(math.floor((times[-1] - times[0]) * rate + 1e-9)) + 1
    return times[0] + np.arange(count) / rate, rate


def resample(motion, frame_times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The motion's root positions (T, 3) and local rotations (T, J, 4) at ``frame_times``: the samples
    themselves where the times are theirs, else linear (positions) and slerp (rotations) between the two around."""
    times = np.asarray(motion.times, dtype=float)
    visible = np.asarray(motion.visible, dtype=bool)
    root = _fill(np.asarray(motion.root, dtype=float), visible)
    rotations = _fill(np.asarray(motion.rotations, dtype=float), visible)
    if len(frame_times) == len(times) and np.allclose(frame_times, times, rtol=0, atol=1e-9):
        return root, rotations
    clamped = np.clip(frame_times, times[0], times[-1])
    positions = np.stack([np.interp(clamped, times, root[:, c]) for c in range(3)], axis=1)
    out = np.empty((len(frame_times), rotations.shape[1], 4))
    for j in range(rotations.shape[1]):
        out[:, j] = Slerp(times, Rotation.from_quat(rotations[:, j]))(clamped).as_quat()
    return positions, out


def _fill(values: np.ndarray, visible: np.ndarray) -> np.ndarray:
    """Where the character is absent, the nearest sample where it is present (as the glTF export does)."""
    if visible.all() or not visible.any():
        return values
    present = np.flatnonzero(visible)
    nearest = present[np.abs(present[None, :] - np.arange(len(values))[:, None]).argmin(axis=1)]
    return values[nearest]


def euler_channels(quats: np.ndarray) -> np.ndarray:
    """Local rotations (T, 4), z-up ``(x, y, z, w)``, as the BVH channels' angles (T, 3) in degrees, in
    :data:`JOINT_CHANNELS` order (Z, X, Y of the y-up frame), each unwrapped over time.

    >>> euler_channels(np.array([[0.0, 0.0, math.sin(math.pi / 8), math.cos(math.pi / 8)]])).round(6).tolist()  # yaw
    [[-0.0, 0.0, 45.0]]
    """
    quats = quaternions_to_y_up(quats)
    angles = Rotation.from_quat(quats).as_euler(EULER_ORDER, degrees=True)
    return np.rad2deg(np.unwrap(np.deg2rad(angles), axis=0)) if len(angles) > 1 else angles


def _number(value: float) -> str:
    text = f"{value:.{DIGITS}f}"
    return "0" if float(text) == 0 else text.rstrip("0").rstrip(".")


def bvh_text(motion, fps: float | None = None) -> str:
    """One character's motion (an :class:`app.export.skeleton.Motion`) as BVH text (module docstring).

    ``fps``: the frame rate (default: the motion's own, where its samples are evenly spaced)."""
    rig = motion.rig
    bones, parents = tuple(rig.bones), tuple(int(p) for p in rig.parents)
    offsets = np.asarray(rig.offsets, dtype=float)
    if len(bones) != len(parents) or offsets.shape != (len(bones), 3) or parents[0] != -1:
        raise ValueError(f"rig {rig.category!r}: bones, parents and offsets disagree (or the first bone is no root)")
    if any(not 0 <= p < j for j, p in enumerate(parents[1:], start=1)):
        raise ValueError(f"rig {rig.category!r}: every bone's parent must come before it")
    children = _children(parents)
    lines = ["HIERARCHY"]

    def write(j: int, depth: int) -> None:
        pad = "\t" * depth
        if j == 0:
            lines.append(f"ROOT {bones[0]}")
            offset = np.zeros(3)  # the position channels carry the hips' world position
            channels = ROOT_CHANNELS
        else:
            lines.append(f"{pad}JOINT {bones[j]}")
            offset = to_y_up(offsets[j]) * CENTIMETRES
            channels = JOINT_CHANNELS
        lines.append(pad + "{")
        lines.append(f"{pad}\tOFFSET {' '.join(_number(v) for v in offset)}")
        lines.append(f"{pad}\tCHANNELS {len(channels)} {' '.join(channels)}")
        for child in children[j]:
            write(child, depth + 1)
        if not children[j]:
            end = to_y_up(offsets[j]) * CENTIMETRES * END_SITE_FRACTION
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{",
                          f"{pad}\t\tOFFSET {' '.join(_number(v) for v in end)}", f"{pad}\t}}"])
        lines.append(pad + "}")

    write(0, 0)
    frame_times, rate = evenly_sampled(motion.times, fps)
    root, rotations = resample(motion, frame_times)
    order = [j for j in _depth_first(children)]  # the channels' order in a frame: the hierarchy's
    columns = [to_y_up(root) * CENTIMETRES]
    for j in order:
        columns.append(euler_channels(rotations[:, j]))
    table = np.concatenate(columns, axis=1)
    lines += ["MOTION", f"Frames: {len(frame_times)}", f"Frame Time: {1.0 / rate:.6f}"]
    lines += [" ".join(_number(v) for v in row) for row in table]
    return "\n".join(lines) + "\n"


def _depth_first(children: list[list[int]]) -> list[int]:
    out, stack = [], [0]
    while stack:
        j = stack.pop()
        out.append(j)
        stack.extend(reversed(children[j]))
    return out


def bvh_files(motions: dict) -> dict[str, bytes]:
    """``<character id>.bvh`` for each motion of ``motions`` (:func:`app.export.skeleton.motions`)."""
    return {f"{character}.bvh": bvh_text(motion).encode("utf-8") for character, motion in motions.items()}
