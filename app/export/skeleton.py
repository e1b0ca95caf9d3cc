"""Characters with bodies: a humanoid skeleton, its postures from the snippet's statuses and relations, and a
low-poly body skinned to it.

The skeleton uses the VRM 1.0 / Unity humanoid bone names (:data:`BONES`, parents before children), so
retargeting tools recognise it. :func:`rig_for` sizes it per character category from the spec's character
geometry: the stature from the head anchor, the arms long enough to reach the hand anchors with the elbow bent,
the legs long enough to keep a sitter's feet on the floor from the spec's highest seat where that is possible.

Frames: the project's (z-up, +x forward, +y left, metres). The rest pose stands upright, arms straight out
sideways (a T-pose), facing +x, and every bone's rest frame is aligned with the world axes, so a bone's local
rotation is a rotation in world-aligned axes at rest, and its inverse bind matrix is a translation.

:func:`motions` poses every character of an animation (``app.animation.animate``'s, or the keyframes alone):

* **standing**: hips over the character's position, feet under the hips;
* **walking** (``walking`` labels, and any sample an upright character moves or turns in): a gait whose step
  length follows the walk's speed, with the feet **planted** during stance: the steps are placed along the
  distance the hips travel (turning on the spot counts as travel too), so a stance foot stays where it was put,
  and two-bone IK bends the knees to reach it; the hips sink just enough for the legs to reach;
* **sitting** (anchored on a ``seat``): the hips at the seat's height over the back of the seat, facing the
  seat's front, thighs forward, knees bent, feet on the floor in front of the seat (IK);
* **lying** (``recline`` of the track): the body tipped back about its feet as ``gltf`` lays the figures;
* **holding**: the hand (right or left, the one whose anchor is nearer the item) at the held item, the other arm
  free; **reaching** down or forward while an item passes into or out of the hand (the spine bends forward as
  far as the arm needs);
* **looking and talking**: the neck and head carry the solved head yaw; an edge whose category has a talking
  gesture adds a small hand gesture;
* **statuses** (eating, cooking, chopping, presenting, cutting, ...): simple arm cycles chosen by the status's
  name from the spec's gesture table (``dsl.spec``'s defaults, extended by a spec's ``gesture:`` keys).

Postures blend: a sitter sits down (and gets up) over :data:`BLEND` seconds inside its seated stretch, hands
move to and from what they hold or do over :data:`BLEND` seconds.

Deterministic: plain arithmetic on the animation's samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dsl.descriptions import attachments
from dsl.spec import DEFAULT_GESTURES, Gesture, Spec
from snippet.model import Snippet

BONES: tuple[str, ...] = (
    "hips", "spine", "chest", "neck", "head",
    "leftShoulder", "leftUpperArm", "leftLowerArm", "leftHand",
    "rightShoulder", "rightUpperArm", "rightLowerArm", "rightHand",
    "leftUpperLeg", "leftLowerLeg", "leftFoot", "leftToes",
    "rightUpperLeg", "rightLowerLeg", "rightFoot", "rightToes",
)
PARENTS: tuple[int, ...] = (-1, 0, 1, 2, 3, 2, 5, 6, 7, 2, 9, 10, 11, 0, 13, 14, 15, 0, 17, 18, 19)
INDEX = {name: i for i, name in enumerate(BONES)}

REFERENCE_STATURE = 1.7  # metres: the proportions below are for a body this tall, scaled to the category's
HEAD_TOP = 0.1  # metres from the head anchor (about the eyes) to the top of the head (as dsl.spec's HEAD_TOP)
SOLE = 0.01  # metres from the floor to the toes joint of a foot flat on the floor
ANKLE = 0.07  # metres from the floor to the ankle of a foot flat on the floor (at the reference stature)
SIT_LIFT = 0.02  # metres from the seat to the hips joint of a sitter (the thighs' mesh lies above the bones)
SEAT_BACK = 0.08  # metres the sitter's hips sit behind the seat point, so that the thighs lie on the seat
FOOT_SPREAD = 0.1  # metres from the body's middle to each foot, standing
BLEND = 0.4  # seconds a change of posture takes
STEP_LIFT = 0.07  # metres a swinging foot lifts at its highest
TURN_TRAVEL = 0.15  # metres of gait per radian turned on the spot (turning is done in small steps)
DOUBLE_SUPPORT = 0.2  # the part of a step both feet are on the floor
SWING_SECONDS = 0.3  # the shortest swing of a foot: a quicker shift steps in time, not in distance
LIFT_OFF = 0.05  # the part of a swing at each end where the foot only lifts (or sets down), not moving on
SWING_RAMP = 0.2  # the part of a swing's move at each end where the foot speeds up (or slows down)
MOVING = 1e-4  # metres (or radians) per sample above which an upright character counts as moving
DENSE_FPS = 5.0  # samples per second from which the samples are an animation (below: the keyframes alone)
REACH = 0.97  # the part of a limb's length IK stretches it to at most (a straight limb cannot be bent by IK)


# -- rotations (vectorised; quaternions are (x, y, z, w)) -----------------------------------------------------


def _rot(axis: int, angle) -> np.ndarray:
    """(..., 3, 3) rotations by ``angle`` about the x (0), y (1) or z (2) axis."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i], out[..., j, j] = c, c
    out[..., i, j], out[..., j, i] = -s, s
    return out


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of unit quaternions ``(x, y, z, w)``.

    >>> quat_to_matrix(np.array([0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)])).round(6).tolist()
    [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    """
    q = np.asarray(q, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - z * w)
    out[..., 0, 2] = 2 * (x * z + y * w)
    out[..., 1, 0] = 2 * (x * y + z * w)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - x * w)
    out[..., 2, 0] = 2 * (x * z - y * w)
    out[..., 2, 1] = 2 * (y * z + x * w)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(x, y, z, w)`` with ``w >= 0`` of (..., 3, 3) rotation matrices (Shepperd's method).

    >>> m = _rot(2, np.array([0.3, -2.0]))
    >>> bool(np.allclose(quat_to_matrix(matrix_to_quat(m)), m))
    True
    """
    m = np.asarray(m, dtype=float)
    flat = m.reshape(-1, 3, 3)
    out = np.empty((len(flat), 4))
    trace = flat[:, 0, 0] + flat[:, 1, 1] + flat[:, 2, 2]
    diag = np.stack([flat[:, 0, 0], flat[:, 1, 1], flat[:, 2, 2], trace], axis=1)
    pick = np.argmax(diag, axis=1)
    for case in range(4):
        rows = pick == case
        if not rows.any():
            continue
        r = flat[rows]
        if case == 3:
            s = np.sqrt(1.0 + trace[rows]) * 2
            q = np.stack([(r[:, 2, 1] - r[:, 1, 2]) / s, (r[:, 0, 2] - r[:, 2, 0]) / s,
                          (r[:, 1, 0] - r[:, 0, 1]) / s, s / 4], axis=1)
        else:
            i, j, k = case, (case + 1) % 3, (case + 2) % 3
            s = np.sqrt(np.maximum(1.0 + r[:, i, i] - r[:, j, j] - r[:, k, k], 1e-12)) * 2
            q = np.empty((len(r), 4))
            q[:, i] = s / 4
            q[:, j] = (r[:, j, i] + r[:, i, j]) / s
            q[:, k] = (r[:, k, i] + r[:, i, k]) / s
            q[:, 3] = (r[:, k, j] - r[:, j, k]) / s
        out[rows] = q
    out *= np.where(out[:, 3:] < 0, -1.0, 1.0)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    return out.reshape(m.shape[:-2] + (4,))


def _unit(v: np.ndarray, fallback: np.ndarray | None = None) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    out = v / np.maximum(n, 1e-12)
    if fallback is not None:
        out = np.where(n > 1e-9, out, fallback)
    return out


def _frame(rest_dir, rest_hinge, direction, hinge) -> np.ndarray:
    """(T, 3, 3) rotations taking the rest pair of orthonormal axes to ``(direction, hinge)`` (made orthonormal)."""
    d = _unit(direction)
    h = _unit(hinge - np.sum(hinge * d, axis=-1, keepdims=True) * d)
    target = np.stack([d, h, np.cross(d, h)], axis=-1)
    d0, h0 = np.asarray(rest_dir, float), np.asarray(rest_hinge, float)
    rest = np.stack([d0, h0, np.cross(d0, h0)], axis=-1)
    return target @ rest.T


def _two_bone(start: np.ndarray, target: np.ndarray, a: float, b: float, pole: np.ndarray):
    """Two-bone IK: the middle joint (elbow, knee) of a chain of lengths ``a`` and ``b`` from ``start`` towards
    ``target``, bent towards ``pole`` (a direction); the end joint where the chain reaches (``target`` when
    within reach) and the hinge axis ``cross(bend, along)``."""
    offset = target - start
    dist = np.linalg.norm(offset, axis=-1)
    along = _unit(offset, np.array([0.0, 0.0, -1.0]))
    reach = np.clip(dist, abs(a - b) + 1e-6, REACH * (a + b))
    bend = pole - np.sum(pole * along, axis=-1, keepdims=True) * along
    bend = _unit(bend, _unit(np.cross(along, np.array([0.0, 1.0, 0.0])) + 1e-9))
    cos_a = np.clip((a * a + reach * reach - b * b) / (2 * a * reach), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a * cos_a)
    middle = start + a * (cos_a[:, None] * along + sin_a[:, None] * bend)
    end = start + reach[:, None] * along
    return middle, end, _unit(np.cross(bend, along))


# -- the rig ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Rig:
    """The skeleton of one character category, in its rest pose (see the module's docstring).

    ``offsets[j]`` is the rest translation of bone j's head from its parent's head (hips: from the character's
    base point), metres, z-up. The other fields say what the postures need: the standing ``stature``, the hand
    anchors the rig was sized to reach (``hands``, body frame: ``(x, y, z)``), the head anchor (``head``).
    """

    category: str
    bones: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    stature: float = REFERENCE_STATURE
    hands: tuple[tuple[float, float, float], ...] = ()
    head: tuple[float, float, float] = (0.05, 0.0, 1.6)

    @property
    def rest(self) -> np.ndarray:
        """(J, 3) every bone head's position at rest, from the base point."""
        out = np.zeros((len(self.bones), 3))
        for j, p in enumerate(self.parents):
            out[j] = self.offsets[j] + (out[p] if p >= 0 else 0.0)
        return out

    def length(self, bone: str) -> float:
        """The distance from a bone's head to its (first) child's head: the bone's length."""
        j = INDEX[bone]
        child = self.parents.index(j)
        return float(np.linalg.norm(self.offsets[child]))

    @property
    def scale(self) -> float:
        return self.stature / REFERENCE_STATURE


def rig_for(spec: Spec, category: str) -> Rig:
    """The rig of a character category of ``spec``, sized from its geometry.

    The stature is the head anchor's height plus :data:`HEAD_TOP` (1.7 m for the shipped specs' 1.6 m head
    anchors) and the reference proportions scale with it; the head bone sits under the head anchor, the arms are
    lengthened where a hand anchor lies beyond :data:`REACH` of a bent arm, the legs where the spec's highest
    seat would leave a sitter's feet off the floor (a bar stool).

    >>> from dsl.spec import load_spec
    >>> rig = rig_for(load_spec("specs/restaurant.yaml"), "waiter")
    >>> rig.bones[:5], round(rig.stature, 3), rig.rest[BONES.index("head")].round(3).tolist()
    (('hips', 'spine', 'chest', 'neck', 'head'), 1.7, [0.0, 0.0, 1.52])
    >>> round(rig.length("leftUpperArm") + rig.length("leftLowerArm"), 3)
    0.55
    """
    c = spec.categories[category]
    if not c.is_character:
        raise ValueError(f"{category!r} is not a character category of {spec.venue!r}")
    head = c.head
    head_height = head.height if head is not None else c.height - HEAD_TOP
    stature = head_height + HEAD_TOP
    s = stature / REFERENCE_STATURE
    head_xy = tuple(head.offset) if head is not None else (0.0, 0.0)
    hands = tuple((float(h.offset[0]), float(h.offset[1]), float(h.height)) for h in c.hands) or (
        (0.3 * s, -0.15 * s, 1.0 * s), (0.3 * s, 0.15 * s, 1.0 * s))
    hip, ankle = 0.90 * s, ANKLE * s
    head_z = head_height - 0.08 * s
    neck_z = head_z - 0.10 * s
    shoulder_z = neck_z - 0.03 * s
    shoulder_y = 0.19 * s
    upper, lower = 0.30 * s, 0.25 * s
    # the arms reach every hand anchor with the elbow bent (at most 90% of their length) from the standing shoulder
    need = max(math.dist((0.0, math.copysign(shoulder_y, y), shoulder_z), (x, y, z)) for x, y, z in hands)
    arm = max(1.0, need / (0.9 * (upper + lower)))
    upper, lower = upper * arm, lower * arm
    # a sitter's feet reach the floor from the highest seat, in front of it (an ankle 60% of the leg ahead)
    seats = [seat.height for other in spec.categories.values() for seat in other.seats]
    drop = max(seats, default=0.0) + SIT_LIFT - ankle
    leg = hip - ankle
    if drop > 0.8 * REACH * leg:
        hip = ankle + drop / (0.8 * REACH)
        leg = hip - ankle
    knee = ankle + leg / 2
    foot = 0.13 * s
    rest = {
        "hips": (0, 0, hip), "spine": (0, 0, hip + 0.10 * s), "chest": (0, 0, hip + 0.27 * s),
        "neck": (0, 0, neck_z), "head": (0, 0, head_z),
    }
    for side, sign in (("left", 1.0), ("right", -1.0)):
        rest[f"{side}Shoulder"] = (0, sign * 0.03 * s, shoulder_z - 0.01 * s)
        rest[f"{side}UpperArm"] = (0, sign * shoulder_y, shoulder_z)
        rest[f"{side}LowerArm"] = (0, sign * (shoulder_y + upper), shoulder_z)
        rest[f"{side}Hand"] = (0, sign * (shoulder_y + upper + lower), shoulder_z)
        rest[f"{side}UpperLeg"] = (0, sign * 0.09 * s, hip)
        rest[f"{side}LowerLeg"] = (0, sign * 0.09 * s, knee)
        rest[f"{side}Foot"] = (0, sign * 0.09 * s, ankle)
        rest[f"{side}Toes"] = (foot, sign * 0.09 * s, SOLE)
    positions = np.array([rest[b] for b in BONES], dtype=float)
    offsets = positions - np.array([positions[p] if p >= 0 else np.zeros(3) for p in PARENTS])
    return Rig(category, BONES, PARENTS, offsets, stature, hands, (*head_xy, head_height))


# -- motion and forward kinematics -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Motion:
    """One character over the whole animation: the hips' world position and every bone's local rotation (relative
    to the rest pose, in the parent's frame; the hips' is its world rotation) at each sample time."""

    id: str
    rig: Rig
    times: np.ndarray  # (T,)
    root: np.ndarray  # (T, 3)
    rotations: np.ndarray  # (T, J, 4)
    visible: np.ndarray  # (T,) bool
    statuses: tuple[tuple[str, float, float], ...]  # (status, start s, end s), time-ordered


def world_matrices(motion: Motion) -> np.ndarray:
    """(T, J, 4, 4) every bone's world transform (forward kinematics, z-up): its rotation from the rest pose and
    its head's position.

    >>> rig = Rig("r", ("hips", "spine"), (-1, 0), np.array([[0.0, 0, 1], [0, 0, 0.5]]))
    >>> turn = np.array([[[0, 0, 0, 1.0], [0, math.sin(math.pi / 4), 0, math.cos(math.pi / 4)]]])
    >>> m = Motion("m", rig, np.zeros(1), np.array([[0.0, 0, 1]]), turn, np.ones(1, bool), ())
    >>> world_matrices(m)[0, 1, :3, 3].round(6).tolist()   # the spine's head: 0.5 m over the hips
    [0.0, 0.0, 1.5]
    """
    rig = motion.rig
    local = quat_to_matrix(motion.rotations)
    t, j = local.shape[:2]
    out = np.zeros((t, j, 4, 4))
    out[..., 3, 3] = 1.0
    for b, p in enumerate(rig.parents):
        if p < 0:
            out[:, b, :3, :3] = local[:, b]
            out[:, b, :3, 3] = motion.root
        else:
            out[:, b, :3, :3] = out[:, p, :3, :3] @ local[:, b]
            out[:, b, :3, 3] = out[:, p, :3, 3] + np.einsum("tij,j->ti", out[:, p, :3, :3], rig.offsets[b])
    return out


def world_joints(motion: Motion) -> np.ndarray:
    """(T, J, 3) each bone head's world position."""
    return world_matrices(motion)[..., :3, 3]


# -- gestures: the arm cycles of statuses ------------------------------------------------------------------------

# Each motion of dsl.spec's GESTURE_MOTIONS (a spec's `gesture:` names one): the hand's path relative to its
# shoulder, in the chest's frame (x forward, y towards the body's middle, z up; metres at the reference stature):
# centre + a cos(2πφ) + b sin(2πφ) over a cycle of `period` seconds; `both`: both hands do it (mirrored), else the
# gesture's arm.
@dataclass(frozen=True)
class GestureShape:
    centre: tuple[float, float, float]
    a: tuple[float, float, float] = (0.0, 0.0, 0.0)
    b: tuple[float, float, float] = (0.0, 0.0, 0.0)
    both: bool = False


GESTURE_SHAPES: dict[str, GestureShape] = {
    "to mouth": GestureShape((0.265, 0.11, -0.05), (-0.115, 0.06, 0.15)),  # from the plate to the mouth and back
    "stir": GestureShape((0.38, 0.1, -0.38), (0.06, 0.0, 0.0), (0.0, 0.06, 0.0)),
    "chop": GestureShape((0.38, 0.08, -0.4), (0.0, 0.0, 0.07)),
    "cut": GestureShape((0.4, 0.1, 0.0), (0.03, 0.0, 0.03), (0.0, 0.04, 0.0), both=True),  # hands at a head's height
    "point": GestureShape((0.5, -0.05, 0.08), (0.0, 0.0, 0.04)),
    "present": GestureShape((0.3, -0.05, -0.15), (0.03, 0.05, 0.04), (0.0, 0.0, 0.03)),
    "talk": GestureShape((0.3, 0.06, -0.32), (0.0, 0.04, 0.03), (0.03, 0.0, 0.0)),
    "wave": GestureShape((0.12, -0.12, 0.45), (0.0, 0.0, 0.0), (0.0, 0.09, 0.0)),
    "raise hand": GestureShape((0.12, -0.02, 0.5), (0.0, 0.0, 0.02)),
    "clap": GestureShape((0.35, 0.16, -0.2), (0.0, 0.04, 0.0), both=True),
    "write": GestureShape((0.38, 0.1, -0.5), (0.03, 0.0, 0.0), (0.0, 0.03, 0.0)),
    "pour": GestureShape((0.42, 0.05, -0.28), (0.0, 0.0, 0.03)),
    "shake": GestureShape((0.3, 0.15, -0.1), (0.0, 0.0, 0.08), both=True),
    "read": GestureShape((0.3, 0.14, -0.35), (0.0, 0.0, 0.01), both=True),
}


def gestures_of(spec: Spec) -> dict[str, Gesture]:
    """The gesture of each edge category name the spec has or the defaults know (``Spec.gesture_of``)."""
    names = sorted(set(spec.edges) | set(DEFAULT_GESTURES))
    return {name: g for name in names if (g := spec.gesture_of(name)) is not None}


# -- postures --------------------------------------------------------------------------------------------------


def _cone_max(values: np.ndarray, width: int) -> np.ndarray:
    """Each sample's value, or more where a larger value lies within ``width`` samples: that value scaled by an
    ease falling from 1 to 0 over the distance (a value held stays; the change to it ramps outside it)."""
    values = np.asarray(values, dtype=float)
    out = values.copy()
    if width <= 0:
        return out
    for d in range(1, width + 1):
        w = _ease(1.0 - d / (width + 1))
        out[d:] = np.maximum(out[d:], values[:-d] * w)
        out[:-d] = np.maximum(out[:-d], values[d:] * w)
    return out


def _ramped(mask: np.ndarray, width: int) -> np.ndarray:
    """1 inside the runs of ``mask``, ramping up from 0 over their first ``width`` samples and down over their last
    (the change happens inside the run)."""
    return 1.0 - _cone_max(1.0 - np.asarray(mask, dtype=float), width)


def _ease(w):
    w = np.clip(w, 0.0, 1.0)
    return w * w * (3.0 - 2.0 * w)


def _short_way(quats: np.ndarray) -> None:
    """Turn each bone's quaternion of each sample (``quats``: samples × bones × 4) into the hemisphere of the one
    before it, as it is left (one after another: a sample is flipped where it and the one before, as that one is
    left, point apart), in place.

    A sample's flip is the one before's times the sign of their dot product as they came (a negated quaternion's
    dot product is the negated one, exactly), so the flips are the running product of those signs, but where a dot
    product is exactly zero (no flip there, whatever came before): one at a time from there.

    >>> q = np.array([[[1.0, 0, 0, 0]], [[-1.0, 0, 0, 0]], [[-0.6, 0.8, 0, 0]], [[0.0, 0, 1.0, 0]]])
    >>> _short_way(q); q[:, 0, :2].tolist()
    [[1.0, 0.0], [1.0, -0.0], [0.6, -0.8], [0.0, 0.0]]
    """
    if len(quats) < 2:
        return
    dots = np.sum(quats[1:] * quats[:-1], axis=-1)
    if (dots == 0).any():
        for j in range(1, len(quats)):
            flip = np.sum(quats[j] * quats[j - 1], axis=-1) < 0
            quats[j, flip] *= -1
        return
    signs = np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=0)
    flipped = signs < 0
    quats[1:][flipped] *= -1


def _swing_ease(w, ramp: float = SWING_RAMP):
    """How far along its move a swinging foot is (0 to 1) at ``w`` (0 to 1) of the move: its speed rises smoothly
    over the first ``ramp`` of the move, holds, and falls over the last, so it peaks at ``1 / (1 - ramp)`` times
    its average (a smoothstep's peaks at 1.5 times: a foot that must cover a stride in a swing moves no faster
    than it has to).

    >>> [round(float(_swing_ease(w)), 4) for w in (0.0, 0.25, 0.5, 1.0)]
    [0.0, 0.1875, 0.5, 1.0]
    >>> w = np.linspace(0.0, 1.0, 10001)
    >>> round(float(np.diff(_swing_ease(w)).max() * 10000), 3)   # the peak speed against the average
    1.25
    """
    w = np.clip(np.asarray(w, dtype=float), 0.0, 1.0)
    top = 1.0 / (1.0 - ramp)

    def rising(x):  # the integral of a smoothstep of x / ramp over [0, x], x <= ramp
        y = x / ramp
        return top * ramp * (y ** 3 - y ** 4 / 2)

    return np.where(w < ramp, rising(w), np.where(w > 1.0 - ramp, 1.0 - rising(1.0 - w),
                                                   top * (ramp / 2 + w - ramp)))


def _swing_lift(u):
    """How high a swinging foot is (0 to 1 of :data:`STEP_LIFT`) at ``u`` (0 to 1) of its swing: up and down as a
    sine's arch, but twice as quick off the floor and onto it (clear of it by the time it moves on, at
    :data:`LIFT_OFF`).

    >>> [round(float(_swing_lift(u)), 3) for u in (0.0, LIFT_OFF, 0.5, 1.0)]
    [0.0, 0.288, 1.0, 0.0]
    """
    arch = np.sin(math.pi * np.clip(np.asarray(u, dtype=float), 0.0, 1.0))
    return arch * (2.0 - arch)


def _nearest_fill(values: np.ndarray, good: np.ndarray) -> np.ndarray:
    """Rows where ``good`` is False take the nearest good row (all kept when none is good)."""
    values = np.array(values, dtype=float)
    if good.all() or not good.any():
        return values
    idx = np.flatnonzero(good)
    pos = np.searchsorted(idx, np.arange(len(values)))
    left = idx[np.clip(pos - 1, 0, len(idx) - 1)]
    right = idx[np.clip(pos, 0, len(idx) - 1)]
    pick = np.where(np.abs(np.arange(len(values)) - left) <= np.abs(right - np.arange(len(values))), left, right)
    return values[pick]


def _wrap(a):
    return (np.asarray(a, dtype=float) + math.pi) % (2 * math.pi) - math.pi


def _unwrap_fill(yaw: np.ndarray, good: np.ndarray) -> np.ndarray:
    return np.unwrap(_nearest_fill(yaw, good))


def lying_pivot(category, rig: Rig) -> tuple[float, float]:
    """Where a character's figure turns about to lie down, from its lying position (the body's centre on the
    mattress): half its lying length towards its feet, and up by as far as its skinned body (:func:`body_mesh`
    of ``rig``) reaches behind its bones, so that lying on its back the body rests on the mattress, neither in it
    nor over it (its torso's half depth, 0.12 m at 1.7 m tall; the spec's footprint bands, the cylinders the
    figures were before the skeleton, are 0.2 m in radius and left the skinned back 8 cm over the mattress).

    >>> from dsl.spec import load_spec
    >>> bay = load_spec("examples/venues/hospital-bay.yaml")
    >>> lying_pivot(bay.categories["patient"], rig_for(bay, "patient"))
    (0.875, 0.12)
    """
    behind = -float(body_mesh(rig).positions[:, 0].min())  # the rest pose faces +x: its back is the lowest x
    return category.lying.length / 2, round(behind, 6)


def reclined(positions: np.ndarray, yaw: np.ndarray, recline: np.ndarray, pivot: tuple[float, float]):
    """Where a character's figure stands and how it is tipped, where it is laid down by ``recline`` (0 upright, 1
    lying, per sample): its base (the feet, z-up) and the angle it is tipped back by about its left-right axis, a
    quarter turn lying. Lying, the figure's middle is over the pose's position (the body's centre on the mattress)
    with its feet towards the way it faces (``pivot``: :func:`lying_pivot`), as the spec language lays a lying
    body; between, it is part of the way there.

    >>> base, tilt = reclined(np.array([[1.0, 0.0, 0.55]]), np.array([0.0]), np.array([1.0]), (0.85, 0.1))
    >>> base.round(6).tolist(), round(float(tilt[0]), 6)
    ([[1.85, 0.0, 0.65]], 1.570796)
    """
    r = np.asarray(recline, dtype=float)
    yaw = np.asarray(yaw, dtype=float)
    base = np.array(positions, dtype=float, copy=True)
    base[:, 0] += np.cos(yaw) * pivot[0] * r
    base[:, 1] += np.sin(yaw) * pivot[0] * r
    base[:, 2] += pivot[1] * r
    return base, r * (math.pi / 2)


@dataclass
class _Track:
    """What posing reads of one instance's samples, the same for an animation's track and the keyframes alone."""

    id: str
    category: str
    kind: str
    positions: np.ndarray
    yaw: np.ndarray
    head: np.ndarray
    visible: np.ndarray
    labels: tuple
    parent: tuple
    anchors: tuple
    recline: np.ndarray | None


def _tracks(snippet: Snippet, spec: Spec, animation) -> tuple[dict[str, _Track], np.ndarray]:
    """Every track of the animation as :class:`_Track`, and the keyframe in effect at each sample.

    The keyframes alone (``gltf.keyframe_samples``) carry no labels nor placements: they come from the
    keyframes' statuses and attachments."""
    times = np.asarray(animation.times, dtype=float)
    n = len(times)
    frames = getattr(animation, "keyframe_frames", None)
    if frames is None:
        frames = np.searchsorted(times, np.asarray(animation.keyframe_times, dtype=float) - 1e-9)
    frames = np.asarray(frames, dtype=int)
    hold = int(getattr(animation, "hold_frames", 1))
    out = {}
    links = None
    for node_id, t in animation.tracks.items():
        labels = getattr(t, "labels", None)
        parent = getattr(t, "parent", None)
        anchors = getattr(t, "anchors", None) or None
        if labels is None or parent is None:
            if links is None:
                links = [{link.child: link for link in attachments(spec, snippet.keyframes, k)}
                         for k in range(len(snippet.keyframes))]
            k_of = np.clip(np.searchsorted(frames, np.arange(n), side="right") - 1, 0, len(frames) - 1)
            parent = tuple(links[k][node_id].parent if node_id in links[k] else None for k in k_of)
            anchors = tuple(links[k][node_id].anchor if node_id in links[k] else None for k in k_of)
            labels = tuple("" for _ in k_of)
        if anchors is None:
            anchors = tuple(None for _ in range(n))
        out[node_id] = _Track(node_id, t.category, t.kind, np.asarray(t.positions, float), np.asarray(t.yaw, float),
                              np.asarray(t.head, float), np.asarray(t.visible, bool), tuple(labels), tuple(parent),
                              tuple(anchors), None if getattr(t, "recline", None) is None
                              else np.asarray(t.recline, dtype=float))
    return out, _in_effect(frames, hold, n, out)


def _in_effect(frames: np.ndarray, hold: int, n: int, tracks: dict[str, _Track]) -> dict[str, np.ndarray]:
    """Per character, the keyframe whose statuses and relations hold at each sample: the keyframe held, or in a
    transition the one whose label the sample has (the one before up to the middle, where both or neither)."""
    out = {}
    for node_id, t in tracks.items():
        k_of = np.zeros(n, dtype=int)
        for k in range(len(frames)):
            start = frames[k]
            end = frames[k + 1] if k + 1 < len(frames) else n
            k_of[start:end] = k
            if k + 1 >= len(frames):
                continue
            held = min(start + hold, end)
            mid = (held + end) / 2
            before, after = t.labels[start], t.labels[end] if end < n else t.labels[-1]
            for j in range(held, end):
                if t.labels[j] == after and t.labels[j] != before:
                    k_of[j] = k + 1
                elif t.labels[j] == before and t.labels[j] != after:
                    k_of[j] = k
                else:
                    k_of[j] = k + 1 if j >= mid else k
        k_of[:frames[0]] = 0
        out[node_id] = k_of
    return out


def motions(snippet: Snippet, spec: Spec, animation) -> dict[str, Motion]:
    """Every character of the snippet posed over the animation's samples (``app.animation.animate``'s result, or
    ``gltf.keyframe_samples``'s keyframes alone), in instance order.

    >>> from snippet.io import read_snippet
    >>> from dsl.spec import load_spec
    >>> from app.animation import animate
    >>> snippet, spec = read_snippet("tests/data/serve-food-posed.json"), load_spec("specs/restaurant.yaml")
    >>> moved = motions(snippet, spec, animate(snippet, spec))
    >>> sorted(moved), moved["waitress"].rotations.shape[1:]
    (['customer1', 'customer2', 'waitress'], (21, 4))
    >>> moved["customer1"].statuses[:2]
    (('sitting', 0.0, 31.45), ('eating', 9.95, 21.9))
    """
    tracks, effect = _tracks(snippet, spec, animation)
    times = np.asarray(animation.times, dtype=float)
    fps = (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 and times[-1] > times[0] else 1.0
    table = gestures_of(spec)
    out = {}
    for node_id, track in tracks.items():
        category = spec.categories.get(track.category)
        if category is None or not category.is_character:
            continue
        poser = _Poser(snippet, spec, rig_for(spec, track.category), track, tracks, effect[node_id], times, fps,
                       table)
        out[node_id] = poser.motion()
    return out


class _Poser:
    """One character's posture at every sample (vectorised over the samples)."""

    def __init__(self, snippet, spec, rig, track, tracks, effect, times, fps, table):
        self.snippet, self.spec, self.rig, self.track = snippet, spec, rig, track
        self.tracks, self.effect, self.times, self.fps, self.table = tracks, effect, times, fps, table
        self.n = len(times)
        self.rest = rig.rest
        # the keyframes alone (a sample every few seconds) are posed each on its own: no steps, no blends between
        self.dense = fps >= DENSE_FPS
        self.blend = max(1, int(round(BLEND * fps))) if self.dense else 0
        v = track.visible
        self.visible = v
        self.pos = _nearest_fill(track.positions, v)
        self.yaw = _unwrap_fill(track.yaw, v)
        self.head = _nearest_fill(track.head, v)
        self.recline = (np.zeros(self.n) if track.recline is None
                        else np.nan_to_num(_nearest_fill(np.where(np.isnan(track.recline), 0.0, track.recline), v)))
        if track.recline is not None:
            self.recline = np.where(np.array([a == "lie" for a in track.anchors]), 1.0, self.recline)
            r = np.asarray(track.recline, dtype=float)
            self.recline = np.where(np.isfinite(r), r, self.recline)
        self.s = rig.scale

    # -- what the snippet says at each sample -----------------------------------------------------------------

    def statuses(self) -> tuple[tuple[str, float, float], ...]:
        frames = self.snippet.keyframes
        active = [frames[k].statuses(self.track.id) if self.track.id in frames[k] else frozenset()
                  for k in self.effect]
        spans = []
        names = sorted(set().union(*active)) if active else []
        for name in names:
            on = np.array([name in a for a in active]) & self.visible
            j = 0
            while j < self.n:
                if on[j]:
                    k = j
                    while k + 1 < self.n and on[k + 1]:
                        k += 1
                    end = self.times[k + 1] if k + 1 < self.n else self.times[k]  # until the next sample
                    spans.append((name, float(self.times[j]), float(end)))
                    j = k + 1
                else:
                    j += 1
        spans.sort(key=lambda s: (s[1], s[0]))
        return tuple(spans)

    def gesture_masks(self) -> list[tuple[Gesture, np.ndarray, float]]:
        """The gestures in effect: (gesture, mask over samples, start time of each run) for statuses and the
        interactions the character is the source of."""
        frames = self.snippet.keyframes
        cid = self.track.id
        per_keyframe: dict[int, set[str]] = {}  # a keyframe's names, once: a sample holds its keyframe's
        for k in set(self.effect):
            frame = frames[k]
            names = set(frame.statuses(cid)) if cid in frame else set()
            if cid in frame:
                names |= {c for u, _, c in frame.interactions() if u == cid}
            per_keyframe[k] = names
        names_at = [per_keyframe[k] for k in self.effect]
        out = []
        for name in sorted(set().union(*names_at) if names_at else ()):
            gesture = self.table.get(name)
            if gesture is None or gesture.motion not in GESTURE_SHAPES:
                continue
            mask = np.array([name in a for a in names_at]) & self.visible
            out.append((gesture, mask))
        return out

    def seating(self):
        """Per sample: seated or not, the seat's height, its point and yaw (the seat's front)."""
        n = self.n
        seated = np.zeros(n, dtype=bool)
        height, point, yaw = np.zeros(n), self.pos[:, :2].copy(), self.yaw.copy()
        for j in range(n):
            if self.track.anchors[j] != "seat" or self.track.parent[j] not in self.tracks:
                continue
            chair = self.tracks[self.track.parent[j]]
            category = self.spec.categories[chair.category]
            seats = category.seats or ((category.seat,) if category.seat else ())
            if not seats:
                continue
            c, s = math.cos(chair.yaw[j]), math.sin(chair.yaw[j])
            best = None
            for seat in seats:
                x, y = seat.offset
                wx, wy = chair.positions[j, 0] + c * x - s * y, chair.positions[j, 1] + s * x + c * y
                d = math.hypot(wx - self.pos[j, 0], wy - self.pos[j, 1])
                if best is None or d < best[0]:
                    best = (d, seat.height + chair.positions[j, 2], wx, wy)
            seated[j] = True
            height[j], point[j], yaw[j] = best[1], best[2:], chair.yaw[j]
        return seated, height, point, yaw

    def held(self):
        """Per hand (0 right, 1 left): where the hand is to be (T, 3) and whether (T,): at the item it holds, and
        while an item passes into or out of it (reaching)."""
        n = self.n
        targets, masks = np.zeros((2, n, 3)), np.zeros((2, n), dtype=bool)
        cid = self.track.id
        grasp = max(1, int(round(0.6 * self.fps))) if self.dense else 0
        anchors = np.array([(h[0], h[1]) for h in self.rig.hands[:2]] + [(0.3, 0.15)] * (2 - len(self.rig.hands[:2])))
        side_of_anchor = [0 if a[1] <= 0 else 1 for a in anchors]
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        claims = []  # (held or passing, item, its hand per sample, its samples)
        for item_id in sorted(self.tracks):
            item = self.tracks[item_id]
            if item.kind == "character":
                continue
            holding = np.array([p == cid and a == "hand" for p, a in zip(item.parent, item.anchors, strict=True)])
            holding &= item.visible & self.visible
            if not holding.any():
                continue
            rel = item.positions - self.pos
            lx, ly = c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]
            d = (anchors[None, :, 0] - lx[:, None]) ** 2 + (anchors[None, :, 1] - ly[:, None]) ** 2
            hand = np.array(side_of_anchor)[np.argmin(d, axis=1)]
            # passing into or out of the hand: free and visible next to a sample held, in that sample's hand
            free = np.array([p is None for p in item.parent]) & item.visible & self.visible
            passing = free & (_cone_max(holding.astype(float), grasp) > 0) & ~holding
            hand = np.where(passing, _nearest_fill(hand.astype(float), holding).astype(int), hand)
            claims.append((0, item, hand, holding))
            claims.append((1, item, hand, passing))
        # what a hand holds comes first; an item passing into or out of it only where it holds nothing
        for _, item, hand, samples in sorted(claims, key=lambda claim: claim[0]):
            for j in np.flatnonzero(samples):
                if not masks[hand[j], j]:
                    masks[hand[j], j] = True
                    targets[hand[j], j] = item.positions[j]
        return targets, masks

    # -- the posture ----------------------------------------------------------------------------------------------

    def motion(self) -> Motion:
        rig, n, s = self.rig, self.n, self.s
        rest = self.rest
        seated, seat_z, seat_xy, seat_yaw = self.seating()
        sit = _ramped(seated, self.blend) * seated
        lie = np.clip(self.recline, 0.0, 1.0)
        upright = (~seated) & (lie <= 0.0)

        # the pelvis: facing the seat's front while seated, the body's way otherwise
        body_yaw = self.yaw
        seat_yaw = body_yaw + _wrap(np.where(seated, seat_yaw, body_yaw) - body_yaw)
        pelvis_yaw = body_yaw + sit * _wrap(seat_yaw - body_yaw)
        fwd = np.stack([np.cos(pelvis_yaw), np.sin(pelvis_yaw), np.zeros(n)], axis=1)
        left = np.stack([-np.sin(pelvis_yaw), np.cos(pelvis_yaw), np.zeros(n)], axis=1)
        base = self.pos.copy()
        hip_rest = rest[0, 2]
        leg = rig.length("leftUpperLeg") + rig.length("leftLowerLeg")
        ankle = rest[INDEX["leftFoot"], 2]
        thigh = rig.length("leftUpperLeg")

        # feet: planted steps along the distance travelled, under the hips standing, before the seat sitting
        feet, foot_yaw, lift = self.gait(upright, body_yaw)
        seat_hips = np.concatenate([seat_xy - SEAT_BACK * s * fwd[:, :2], (seat_z + SIT_LIFT)[:, None]], axis=1)
        sit_feet = np.zeros((2, n, 3))
        for f, sign in ((0, -1.0), (1, 1.0)):
            sit_feet[f] = seat_hips + fwd * (thigh + 0.06 * s) + left * sign * FOOT_SPREAD * s
            sit_feet[f, :, 2] = base[:, 2] + ankle
        feet = feet * (1 - sit[None, :, None]) + sit_feet * sit[None, :, None]
        foot_yaw = foot_yaw * (1 - sit[None]) + (body_yaw + sit * _wrap(seat_yaw - body_yaw))[None] * sit[None]
        lift = lift * (1 - sit[None])

        # the hips: as high as the legs reach the feet (a walker's hips sink a little), on the seat sitting
        stand_hips = np.concatenate([base[:, :2], (base[:, 2] + hip_rest)[:, None]], axis=1)
        low = np.full(n, np.inf)
        for f, sign in ((0, -1.0), (1, 1.0)):
            joint = stand_hips + left * sign * 0.09 * s
            flat = np.linalg.norm((feet[f] - joint)[:, :2], axis=1)
            dz = np.sqrt(np.maximum((REACH * 0.995 * leg) ** 2 - flat ** 2, 0.5 * leg ** 2))
            low = np.minimum(low, feet[f, :, 2] + dz)
        smooth = np.convolve(np.pad(low, 3, mode="edge"), np.ones(7) / 7, mode="valid")
        stand_hips[:, 2] = np.minimum(stand_hips[:, 2], np.minimum(smooth, low))
        hips = stand_hips * (1 - sit[:, None]) + seat_hips * sit[:, None]

        # lying: the whole figure tipped back about its feet (as app.export.gltf lays a lying figure)
        tilt = np.zeros(n)
        category = self.spec.categories[self.track.category]
        if lie.any() and category.lying is not None:
            feet_base, tilt = reclined(base, body_yaw, lie, lying_pivot(category, rig))
            up = np.stack([-np.sin(tilt) * np.cos(body_yaw), -np.sin(tilt) * np.sin(body_yaw), np.cos(tilt)], axis=1)
            lying_hips = feet_base + up * hip_rest
            hips = np.where((lie > 0)[:, None], lying_hips, hips)
        pelvis = _rot(2, pelvis_yaw) @ _rot(1, -tilt)

        world = np.zeros((n, len(BONES), 3, 3))
        pos = np.zeros((n, len(BONES), 3))
        world[:, 0], pos[:, 0] = pelvis, hips

        # the spine: twisted from the pelvis to the body's yaw, bent forward as far as the hands need to reach
        twist = _wrap(body_yaw - pelvis_yaw)
        hand_targets, hand_weights = self.hands(body_yaw, hips, sit)
        lean = self.lean(hips, pelvis, hand_targets, hand_weights, twist)
        lean = np.where(lie >= 1.0, 0.0, lean)  # lying flat, no; getting up, it sits up to reach
        # each upper-body bone's world rotation: its heading (yaw about +z), then its pitch about its own left axis,
        # so that the head faces exactly the body's yaw plus the head's, however the spine bends
        nod = self.nod()
        local = np.tile(np.eye(3), (n, len(BONES), 1, 1))
        local[:, 0] = pelvis
        upper_body = (("spine", pelvis_yaw + 0.5 * twist, -tilt + 0.6 * lean),
                      ("chest", body_yaw, -tilt + lean),
                      ("neck", body_yaw + 0.35 * self.head, -tilt + 0.5 * lean + 0.5 * nod),
                      ("head", body_yaw + self.head, -tilt + 0.5 * lean + nod))
        for name, heading, pitch in upper_body:
            b = INDEX[name]
            world[:, b] = _rot(2, heading) @ _rot(1, pitch)
            local[:, b] = np.swapaxes(world[:, PARENTS[b]], -1, -2) @ world[:, b]
            pos[:, b] = pos[:, PARENTS[b]] + np.einsum("tij,j->ti", world[:, PARENTS[b]], rig.offsets[b])
        for name in ("leftShoulder", "rightShoulder"):
            self._fk(world, pos, local, INDEX[name])

        # the arms: two-bone IK to the hands' targets, elbows down and back
        for hand, side, sign in ((0, "right", -1.0), (1, "left", 1.0)):
            upper, lower, wrist = INDEX[f"{side}UpperArm"], INDEX[f"{side}LowerArm"], INDEX[f"{side}Hand"]
            self._fk(world, pos, local, upper)
            chest = world[:, INDEX["chest"]]
            pole = np.einsum("tij,j->ti", chest, np.array([-0.6, sign * 0.5, -1.0]))
            a, b = rig.length(f"{side}UpperArm"), rig.length(f"{side}LowerArm")
            elbow, end, hinge = _two_bone(pos[:, upper], hand_targets[hand], a, b, pole)
            rest_dir, rest_hinge = np.array([0.0, sign, 0.0]), np.array([0.0, 0.0, -sign])
            world[:, upper] = _frame(rest_dir, rest_hinge, elbow - pos[:, upper], hinge)
            world[:, lower] = _frame(rest_dir, rest_hinge, end - elbow, hinge)
            world[:, wrist] = world[:, lower]
            parent = world[:, PARENTS[upper]]
            local[:, upper] = np.swapaxes(parent, -1, -2) @ world[:, upper]
            local[:, lower] = np.swapaxes(world[:, upper], -1, -2) @ world[:, lower]
            pos[:, lower], pos[:, wrist] = elbow, end

        # the legs: two-bone IK to the feet, knees forward (and up, sitting); straight lying
        for f, side, sign in ((0, "right", -1.0), (1, "left", 1.0)):
            upper, lower, foot, toes = (INDEX[f"{side}UpperLeg"], INDEX[f"{side}LowerLeg"], INDEX[f"{side}Foot"],
                                        INDEX[f"{side}Toes"])
            self._fk(world, pos, local, upper)
            target = feet[f].copy()
            target[:, 2] += lift[f]
            straight = pos[:, upper] + np.einsum("tij,j->ti", pelvis, np.array([0.0, 0.0, -leg]))
            target = np.where((lie > 0)[:, None], straight, target)
            pole = fwd + np.array([0.0, 0.0, 0.3]) * sit[:, None] + left * sign * 0.1
            pole = np.where((lie > 0)[:, None], np.einsum("tij,j->ti", pelvis, np.array([1.0, 0.0, 0.0])), pole)
            a, b = rig.length(f"{side}UpperLeg"), rig.length(f"{side}LowerLeg")
            knee, end, hinge = _two_bone(pos[:, upper], target, a, b, pole)
            rest_dir, rest_hinge = np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0])
            world[:, upper] = _frame(rest_dir, rest_hinge, knee - pos[:, upper], hinge)
            world[:, lower] = _frame(rest_dir, rest_hinge, end - knee, hinge)
            flat_foot = _rot(2, foot_yaw[f])
            world[:, foot] = np.where((lie > 0)[:, None, None], pelvis, flat_foot)
            world[:, toes] = world[:, foot]
            local[:, upper] = np.swapaxes(world[:, 0], -1, -2) @ world[:, upper]
            local[:, lower] = np.swapaxes(world[:, upper], -1, -2) @ world[:, lower]
            local[:, foot] = np.swapaxes(world[:, lower], -1, -2) @ world[:, foot]
            local[:, toes] = np.swapaxes(world[:, foot], -1, -2) @ world[:, toes]

        quats = matrix_to_quat(local)
        # each bone's quaternions in the hemisphere of the sample before, so that interpolation turns the short way
        _short_way(quats)
        return Motion(self.track.id, rig, self.times.copy(), hips, quats, self.visible.copy(), self.statuses())

    def _fk(self, world, pos, local, b):
        p = PARENTS[b]
        world[:, b] = world[:, p] @ local[:, b]
        pos[:, b] = pos[:, p] + np.einsum("tij,j->ti", world[:, p], self.rig.offsets[b])

    def gait(self, upright: np.ndarray, body_yaw: np.ndarray):
        """The feet's ankles (2, T, 3), yaws (2, T) and lifts (2, T) of an upright character: under the hips where
        it stands, stepping along where it walks, each planted foot staying put until its next step."""
        n, s = self.n, self.s
        ankle = self.rest[INDEX["leftFoot"], 2]
        left = np.stack([-np.sin(body_yaw), np.cos(body_yaw)], axis=1)
        feet = np.zeros((2, n, 3))
        yaws = np.tile(body_yaw, (2, 1))
        lift = np.zeros((2, n))
        spread = FOOT_SPREAD * s
        for f, sign in ((0, -1.0), (1, 1.0)):
            feet[f, :, :2] = self.pos[:, :2] + sign * spread * left
            feet[f, :, 2] = self.pos[:, 2] + ankle
        # travel: how far the hips go (and turn) between samples while upright and moving
        step_xy = np.linalg.norm(np.diff(self.pos[:, :2], axis=0), axis=1)
        step_turn = np.abs(np.diff(body_yaw))
        travel = np.hypot(step_xy, TURN_TRAVEL * s * step_turn)  # a turn on the way adds little to the walk
        moving = np.zeros(n, dtype=bool)
        moving[1:] |= travel > MOVING
        moving[:-1] |= travel > MOVING
        moving = moving & upright & self.visible & self.dense  # a walker that waits on its way stands
        j = 0
        while j < n:
            if not moving[j]:
                j += 1
                continue
            k = j
            while k + 1 < n and moving[k + 1]:
                k += 1
            start, end = max(j - 1, 0), min(k + 1, n - 1)
            self._steps(feet, yaws, lift, start, end, travel, body_yaw, left, spread, upright & self.visible & ~moving)
            j = k + 1
        return feet, yaws, lift

    def _steps(self, feet, yaws, lift, start, end, travel, body_yaw, left, spread, free):
        """Steps over samples start..end: plants every ``ell`` metres of travel, alternating feet (right first),
        the last foot closing beside the other at the end; each foot swings while the hips travel the part of a
        step before it lands, and stays planted otherwise. A shift too quick for its steps (a swing of fewer than
        :data:`SWING_SAMPLES`) steps in time instead, over as many of the ``free`` samples standing around it as it
        needs: the feet step across while the body shifts."""
        dist = np.concatenate([[0.0], np.cumsum(travel[start:end])])
        total = dist[-1]
        if total < 1e-6:
            return
        span = max(self.times[end] - self.times[start], 1e-6)
        speed = float(np.sum(np.linalg.norm(np.diff(self.pos[start:end + 1, :2], axis=0), axis=1))) / span
        ideal = float(np.clip(0.25 + 0.25 * speed, 0.25, 0.6)) * self.s
        count = max(1, int(round(total / ideal)))
        ell = total / count
        idx = np.arange(start, end + 1)

        def at(d):
            """The hips' point, left direction and yaw when the travel reaches ``d``."""
            i = int(np.clip(np.searchsorted(dist, d, side="left"), 0, len(dist) - 1))
            i0 = max(i - 1, 0)
            w = 0.0 if dist[i] <= dist[i0] else (d - dist[i0]) / (dist[i] - dist[i0])
            p = self.pos[idx[i0], :2] * (1 - w) + self.pos[idx[i], :2] * w
            y = body_yaw[idx[i0]] * (1 - w) + body_yaw[idx[i]] * w
            return p, np.array([-math.sin(y), math.cos(y)]), y

        # plants: (foot, travel where it lands, swing from, swing to); both feet start where they stand and end
        # where they stand at the end
        steps = []
        for i in range(1, count + 2):
            foot = 0 if i % 2 else 1
            if i <= count:
                land = i * ell
                w0 = max(0.0, (i - 1.5 + DOUBLE_SUPPORT / 2) * ell)
                w1 = min(total, (i - 0.5 - DOUBLE_SUPPORT / 2) * ell)
            else:
                land = total
                w0, w1 = total - (0.5 - DOUBLE_SUPPORT / 2) * ell, total
            steps.append((foot, land, w0, w1))
        progress = dist
        shortest = min(int(np.sum((dist >= w0) & (dist <= w1))) for _, _, w0, w1 in steps)
        swing = max(2, int(round(SWING_SECONDS * self.fps)))
        if shortest < swing and count == 1:  # a shift too quick to step in distance: step in time, longer
            want = swing * (count + 1) + 2
            before = after = 0
            while end - start + before + after < want:
                grew = False
                if start - before - 1 >= 0 and free[start - before - 1]:
                    before += 1
                    grew = True
                if end - start + before + after < want and end + after + 1 < self.n and free[end + after + 1]:
                    after += 1
                    grew = True
                if not grew:
                    break
            start, end = start - before, end + after
            idx = np.arange(start, end + 1)
            dist = np.concatenate([np.zeros(before), dist, np.full(after, total)])
            progress = np.linspace(0.0, total, len(idx))
        stand_start, stand_end = feet[:, start, :2].copy(), feet[:, end, :2].copy()
        plants = [stand_start[0], stand_start[1]]
        plant_yaw = [body_yaw[start], body_yaw[start]]
        for foot, land, w0, w1 in steps:
            p, lft, y = at(land)
            sign = -1.0 if foot == 0 else 1.0
            target = p + sign * spread * lft
            if land >= total:
                target = stand_end[foot]
                y = body_yaw[end]
            a = plants[foot]
            ya = plant_yaw[foot]
            for jj, d in zip(idx, progress, strict=True):
                if d < w0:
                    continue
                u = 1.0 if d >= w1 else (d - w0) / max(w1 - w0, 1e-9)
                # the foot lifts before it moves and is down before it stops: no scuff over the floor
                e = float(_swing_ease((u - LIFT_OFF) / (1.0 - 2 * LIFT_OFF)))
                feet[foot, jj, :2] = a + (target - a) * e
                yaws[foot, jj] = ya + (y - ya) * e
                lift[foot, jj] = STEP_LIFT * self.s * float(_swing_lift(u)) if u < 1.0 else 0.0
            plants[foot], plant_yaw[foot] = target, y
        # a foot that has not stepped yet stays where it stood
        for foot in (0, 1):
            first = next((w0 for f, _, w0, _ in steps if f == foot), total)
            for jj, d in zip(idx, progress, strict=True):
                if d < first:
                    feet[foot, jj, :2] = stand_start[foot]
                    yaws[foot, jj] = body_yaw[start]

    def hands(self, body_yaw, hips, sit):
        """Where each hand goes (2, T, 3) and how much it matters (2, T): what it holds or reaches for, else its
        gesture, else hanging at the side (swinging while walking)."""
        n, s, rest = self.n, self.s, self.rest
        c, sn = np.cos(body_yaw), np.sin(body_yaw)
        fwd = np.stack([c, sn, np.zeros(n)], axis=1)
        left = np.stack([-sn, c, np.zeros(n)], axis=1)
        up = np.array([0.0, 0.0, 1.0])
        shoulder_up = rest[INDEX["leftUpperArm"], 2] - rest[0, 2]
        arm = self.rig.length("leftUpperArm") + self.rig.length("leftLowerArm")
        targets = np.zeros((2, n, 3))
        weights = np.zeros((2, n))
        walking = np.array([lab == "walking" for lab in self.track.labels], dtype=float)
        swing_phase = np.cumsum(np.concatenate([[0.0], np.linalg.norm(np.diff(self.pos[:, :2], axis=0), axis=1)]))
        ell = 0.7 * s
        held_targets, held = self.held()
        gestures = self.gesture_masks()
        for hand, sign in ((0, -1.0), (1, 1.0)):
            shoulder = hips + up * shoulder_up + left * sign * rest[INDEX["leftUpperArm"], 1]
            swing = 0.12 * s * np.sin(math.pi * swing_phase / ell + (0 if hand == 0 else math.pi)) * walking
            free = shoulder + left * sign * 0.06 * s - up * (REACH * arm * 0.97) + fwd * (0.04 * s + swing[:, None])
            free = free + fwd * (0.18 * s) * sit[:, None]  # sitting: hands on the thighs
            free[:, 2] += 0.25 * s * sit
            target = free
            # a gesture of the statuses in effect, on its arm (both for a two-handed one)
            for gesture, mask in gestures:
                shape = GESTURE_SHAPES[gesture.motion]
                arm_hand = 0 if gesture.arm == "right" else 1
                if not shape.both and arm_hand != hand:
                    continue
                w = _ramped(mask, self.blend) * mask
                if not w.any():
                    continue
                phase = 2 * math.pi * self.times / max(gesture.period, 1e-3)
                local = (np.asarray(shape.centre)[None] + np.cos(phase)[:, None] * np.asarray(shape.a)[None]
                         + np.sin(phase)[:, None] * np.asarray(shape.b)[None]) * s
                inward = -sign  # towards the body's middle
                g = shoulder + fwd * local[:, :1] + left * inward * local[:, 1:2] + up * local[:, 2:3]
                target = target * (1 - w[:, None]) + g * w[:, None]
            # holding and reaching win
            reach = _cone_max(held[hand].astype(float), self.blend)
            goal = _nearest_fill(held_targets[hand], held[hand])
            target = target * (1 - reach[:, None]) + goal * reach[:, None]
            targets[hand] = target
            weights[hand] = reach
        return targets, weights

    def lean(self, hips, pelvis, targets, weights, twist):
        """How far the spine bends forward (radians, per sample) for the hands to reach their targets: the least
        of a few angles that brings both within reach, eased in and out."""
        n, rest = self.n, self.rest
        arm = REACH * (self.rig.length("leftUpperArm") + self.rig.length("leftLowerArm"))
        angles = np.linspace(0.0, 1.1, 12)
        shoulders = np.stack([rest[INDEX["rightUpperArm"]], rest[INDEX["leftUpperArm"]]]) - rest[0]
        best = np.zeros(n)
        short = np.full(n, np.inf)
        for angle in angles:
            bend = pelvis @ _rot(1, angle) @ np.swapaxes(pelvis, -1, -2)
            worst = np.zeros(n)
            for hand in (0, 1):
                offset = np.einsum("tij,j->ti", pelvis, shoulders[hand])
                shoulder = hips + np.einsum("tij,tj->ti", bend, offset)
                gap = np.linalg.norm(targets[hand] - shoulder, axis=1) - arm
                worst = np.maximum(worst, np.maximum(gap, 0.0) * (weights[hand] > 0))
            better = worst < short - 1e-4
            best = np.where(better, angle, best)
            short = np.minimum(short, worst)
        return _cone_max(best, self.blend)

    def nod(self) -> np.ndarray:
        """A small nod while the character talks to someone (an interaction whose gesture is ``talk``)."""
        frames = self.snippet.keyframes
        cid = self.track.id
        talks = {k: cid in frames[k] and any(  # per keyframe, once
            u == cid and self.table.get(c) is not None and self.table[c].motion == "talk"
            for u, _, c in frames[k].interactions()) for k in set(self.effect)}
        talking = np.array([talks[k] for k in self.effect])
        w = _ramped(talking & self.visible, self.blend) * talking
        return 0.06 * np.sin(2 * math.pi * self.times / 1.3) * w


# -- the body mesh ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SkinnedMesh:
    """Triangles in the rest pose (z-up) with up to four bones and weights per vertex (rows sum to 1)."""

    positions: np.ndarray  # (V, 3)
    normals: np.ndarray  # (V, 3)
    indices: np.ndarray  # (I,) uint32
    joints: np.ndarray  # (V, 4)
    weights: np.ndarray  # (V, 4)


SIDES = 8  # the limbs' and the torso's cross-sections are octagons


class _MeshBuilder:
    def __init__(self):
        self.positions, self.joints, self.weights, self.indices = [], [], [], []

    def vertex(self, p, influences: dict[int, float]) -> int:
        items = sorted(((w, j) for j, w in influences.items() if w > 0), reverse=True)[:4]
        total = sum(w for w, _ in items)
        joints = [j for _, j in items] + [0] * (4 - len(items))
        weights = [w / total for w, _ in items] + [0.0] * (4 - len(items))
        self.positions.append(np.asarray(p, dtype=float))
        self.joints.append(joints)
        self.weights.append(weights)
        return len(self.positions) - 1

    def ring(self, centre, axis, radius: tuple[float, float], influences, side=None) -> list[int]:
        """An octagon around ``centre`` across ``axis``: ``radius`` (a, b) along the two axes across."""
        axis = np.asarray(axis, float) / np.linalg.norm(axis)
        side = np.asarray(side if side is not None else ((1.0, 0, 0) if abs(axis[0]) < 0.9 else (0, 1.0, 0)), float)
        u = side - axis * np.dot(side, axis)
        u /= np.linalg.norm(u)
        v = np.cross(axis, u)
        out = []
        for k in range(SIDES):
            a = 2 * math.pi * k / SIDES
            out.append(self.vertex(np.asarray(centre) + radius[0] * math.cos(a) * u + radius[1] * math.sin(a) * v,
                                   influences))
        return out

    def tube(self, rings: list[list[int]], cap_start=True, cap_end=True, start_infl=None, end_infl=None):
        for r0, r1 in zip(rings, rings[1:], strict=False):
            for k in range(SIDES):
                a, b, c, d = r0[k], r0[(k + 1) % SIDES], r1[(k + 1) % SIDES], r1[k]
                self.indices += [a, b, c, a, c, d]
        for ring, cap, infl, flip in ((rings[0], cap_start, start_infl, True), (rings[-1], cap_end, end_infl, False)):
            if not cap:
                continue
            centre = np.mean([self.positions[i] for i in ring], axis=0)
            joints = self.joints[ring[0]]
            weights = self.weights[ring[0]]
            mid = self.vertex(centre, infl or {j: w for j, w in zip(joints, weights, strict=True) if w > 0})
            for k in range(SIDES):
                a, b = ring[k], ring[(k + 1) % SIDES]
                self.indices += [mid, b, a] if flip else [mid, a, b]

    def done(self) -> SkinnedMesh:
        positions = np.array(self.positions)
        indices = np.array(self.indices, dtype=np.int64)
        tri = indices.reshape(-1, 3)
        # the tubes' winding depends on their axis: make every triangle face away from its bone's middle
        normals = np.zeros_like(positions)
        face = np.cross(positions[tri[:, 1]] - positions[tri[:, 0]], positions[tri[:, 2]] - positions[tri[:, 0]])
        for k in range(3):
            np.add.at(normals, tri[:, k], face)
        normals = _unit(normals, np.array([0.0, 0.0, 1.0]))
        return SkinnedMesh(positions, normals, indices.astype(np.uint32), np.array(self.joints, dtype=np.uint16),
                           np.array(self.weights, dtype=float))


def body_mesh(rig: Rig) -> SkinnedMesh:
    """A low-poly body for the rig (made here, from octagonal tubes and boxes): torso, head with a nose (where it
    looks), arms, hands, legs and feet, each vertex weighted to at most four bones, blended at the joints.

    >>> from dsl.spec import load_spec
    >>> mesh = body_mesh(rig_for(load_spec("specs/restaurant.yaml"), "customer"))
    >>> bool(np.allclose(mesh.weights.sum(axis=1), 1.0)), mesh.joints.shape[1], len(mesh.indices) % 3
    (True, 4, 0)
    """
    s = rig.scale
    r = rig.rest
    m = _MeshBuilder()
    i = INDEX

    def between(a, b, w):
        return {a: 1.0 - w, b: w} if a != b else {a: 1.0}

    # torso: from under the hips to the neck, wider at the chest and shoulders
    hips, spine, chest, neck = r[i["hips"]], r[i["spine"]], r[i["chest"]], r[i["neck"]]
    torso = [
        (hips + (0.0, 0, -0.05 * s), (0.11, 0.17), {i["hips"]: 1.0}),
        (hips + (0.0, 0, 0.06 * s), (0.12, 0.17), between(i["hips"], i["spine"], 0.3)),
        (spine + (0, 0, 0.06 * s), (0.11, 0.15), between(i["spine"], i["chest"], 0.3)),
        (chest + (0, 0, 0.08 * s), (0.12, 0.18), {i["chest"]: 1.0}),
        (neck - (0, 0, 0.05 * s), (0.1, 0.2), {i["chest"]: 0.9, i["neck"]: 0.1}),
    ]
    rings = [m.ring(c, (0, 0, 1), (a * s, b * s), w) for c, (a, b), w in torso]
    m.tube(rings)
    # neck and head
    head = r[i["head"]]
    m.tube([m.ring(neck - (0, 0, 0.03 * s), (0, 0, 1), (0.05 * s, 0.05 * s), {i["neck"]: 1.0}),
            m.ring(head + (0, 0, 0.01 * s), (0, 0, 1), (0.05 * s, 0.05 * s), between(i["neck"], i["head"], 0.7))])
    eye = np.array(rig.head)
    centre = np.array([eye[0] * 0.5, 0.0, eye[2]])
    m.tube([m.ring(head + (0.01 * s, 0, 0.02 * s), (0, 0, 1), (0.08 * s, 0.07 * s), {i["head"]: 1.0}),
            m.ring(centre + (0, 0, -0.02 * s), (0, 0, 1), (0.1 * s, 0.085 * s), {i["head"]: 1.0}),
            m.ring(centre + (0, 0, 0.07 * s), (0, 0, 1), (0.095 * s, 0.08 * s), {i["head"]: 1.0}),
            m.ring(centre + (0, 0, HEAD_TOP * s), (0, 0, 1), (0.06 * s, 0.05 * s), {i["head"]: 1.0})])
    nose = centre + (0.1 * s, 0, -0.02 * s)
    m.tube([m.ring(nose - (0.02 * s, 0, 0), (1, 0, 0), (0.02 * s, 0.02 * s), {i["head"]: 1.0}),
            m.ring(nose + (0.025 * s, 0, 0), (1, 0, 0), (0.012 * s, 0.012 * s), {i["head"]: 1.0})])
    for side, sign in (("left", 1.0), ("right", -1.0)):
        clav, ua, la, hand = (i[f"{side}Shoulder"], i[f"{side}UpperArm"], i[f"{side}LowerArm"], i[f"{side}Hand"])
        axis = (0, sign, 0)
        p_ua, p_la, p_h = r[ua], r[la], r[hand]
        m.tube([m.ring(p_ua - (0, sign * 0.05 * s, 0), axis, (0.055 * s, 0.055 * s), {clav: 0.6, ua: 0.4}),
                m.ring(p_ua + (0, sign * 0.04 * s, 0), axis, (0.05 * s, 0.05 * s), {ua: 1.0}),
                m.ring(p_la, axis, (0.04 * s, 0.04 * s), between(ua, la, 0.5)),
                m.ring(p_h - (0, sign * 0.02 * s, 0), axis, (0.032 * s, 0.032 * s), {la: 1.0}),
                m.ring(p_h + (0, sign * 0.01 * s, 0), axis, (0.03 * s, 0.02 * s), between(la, hand, 0.7)),
                m.ring(p_h + (0, sign * 0.09 * s, 0), axis, (0.04 * s, 0.015 * s), {hand: 1.0})])
        ul, ll, foot, toes = (i[f"{side}UpperLeg"], i[f"{side}LowerLeg"], i[f"{side}Foot"], i[f"{side}Toes"])
        p_ul, p_ll, p_f, p_t = r[ul], r[ll], r[foot], r[toes]
        down = (0, 0, -1)
        # the thigh's flesh lies ahead of its bone (above it, sitting): the bone is where the sitter meets the seat
        m.tube([m.ring(p_ul + (0.04 * s, 0, 0.02 * s), down, (0.08 * s, 0.08 * s), {i["hips"]: 0.5, ul: 0.5}),
                m.ring(p_ul + (0.05 * s, 0, -0.08 * s), down, (0.075 * s, 0.075 * s), {ul: 1.0}),
                m.ring(p_ll + (0.01 * s, 0, 0.0), down, (0.055 * s, 0.055 * s), between(ul, ll, 0.5)),
                m.ring(p_ll + (0, 0, -0.12 * s), down, (0.05 * s, 0.05 * s), {ll: 1.0}),
                m.ring(p_f + (0, 0, 0.03 * s), down, (0.035 * s, 0.035 * s), between(ll, foot, 0.4))])
        # the foot: a box-like tube from the heel to the toes' tips, its sole on the floor
        heel = np.array([p_f[0] - 0.05 * s, p_f[1], 0.0])
        tip = np.array([p_t[0] + 0.06 * s, p_t[1], 0.0])
        fwd = (1, 0, 0)
        rings = [(heel, 0.035, 0.04, {foot: 1.0}), (p_f * (1, 1, 0), 0.045, 0.045, {foot: 1.0}),
                 (p_t * (1, 1, 0), 0.022, 0.045, between(foot, toes, 0.5)), (tip, 0.014, 0.035, {toes: 1.0})]
        m.tube([m.ring(p + (0, 0, high * s), fwd, (high * s, wide * s), w, side=(0, 0, 1))
                for p, high, wide, w in rings])
    return m.done()
