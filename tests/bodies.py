"""The judge of the exported bodies (tests/test_bodies.py, benchmarks/bench_bodies.py): what the joints read back
from a .glb (tests.gltf_tools.Glb, which shares no code with the exporter) do against the scene the animation
describes: where the seats, the floor and the held items are, who sits, walks, stands and holds what.

Measures, in metres:

- ``pelvis``: a sitter's hips joint above the seat's height (its chair's track and the spec's seat), while it
  sits (its seated stretch less ``SETTLE`` seconds at each end, where it sits down or gets up);
- ``sitting_feet`` / ``standing_feet``: the lower foot joint (the toes') above the floor, sitting and standing
  (upright, not walking, not within ``SETTLE`` of a walk or of the seat);
- ``walking_support``: the part of the walking samples with at least one foot within ``FOOT_ON_FLOOR`` of the
  floor (a walk has no flight);
- ``slide``: per step (a run of walking samples where a foot is within ``CONTACT`` of the floor), how far it moves
  over the floor from where it was put down;
- ``holding``: the nearer hand joint's distance from the item it holds (the item's node in the file), while the
  item hangs on the character's hand;
- ``lowest_joint``: the lowest joint over every visible sample (below 0: under the floor);
- ``upright_hips``: the hips joint's height above the floor while standing or walking (a walker's legs bend a
  little; far lower is a crouch, a sign of feet left behind);
- ``facing``: a sitter's hips' yaw against its chair's (radians);
- ``foot_speed``: per swing of a foot (a run of samples its foot joint, the ankle, moves in, the character
  upright), its highest speed over the floor over one sample against the walker's pace then: the hips' highest
  speed within :data:`PACE_WINDOW` of the sample (about a step either side: a foot that closes beside the other as
  the walker stops swings while the hips slow down), or :data:`SLOW_WALK` where that is more (a walker turning on
  the spot steps too); a ratio, bounded by :data:`FOOT_SPEED`.
  :func:`swings` gives each swing's time, speed and pace.

The bound on a foot's speed: in a walk each foot swings for about 40% of the gait cycle and covers a stride (two
steps) while the body covers the same stride over the whole cycle, so a swinging foot moves on average 2.5 times
as fast as the walker; a smooth swing (speeding up from the lift-off, slowing down to the landing) peaks at about
1.5 times its average, so near 3.75 times. A foot faster than 4 times the walker's pace over a sample is a jump,
not a step (serve-food's waitress: 0.33 m in 0.05 s, 5.5 times her 1.2 m/s, before the steps were spread over the
whole swing).
"""

from __future__ import annotations

import math

import numpy as np

from tests.gltf_tools import Glb

SETTLE = 0.5  # seconds at each end of a seated or a standing stretch left out (sitting down, stopping)
CONTACT = 0.03  # metres: a foot this near the floor is on it (a step's contact)
FOOT_ON_FLOOR = 0.02  # metres: the bound for feet on the floor
FOOT_SPEED = 4.0  # a swinging foot's speed at most this many times the walker's pace (see above)
SLOW_WALK = 0.5  # m/s: the least pace a foot's speed is judged against (turning on the spot, a first step)
MOVES = 0.05  # m/s: a foot faster than this over a sample swings
PACE_WINDOW = 0.5  # seconds either side of a sample over which the walker's pace is its hips' highest speed


def _runs(mask: np.ndarray):
    j, n = 0, len(mask)
    while j < n:
        if mask[j]:
            k = j
            while k + 1 < n and mask[k + 1]:
                k += 1
            yield j, k
            j = k + 1
        else:
            j += 1


def _inner(mask: np.ndarray, margin: int) -> np.ndarray:
    out = np.zeros_like(mask)
    for j, k in _runs(mask):
        if k - j + 1 > 2 * margin:
            out[j + margin:k - margin + 1] = True
    return out


def _seat_height(spec, chair_track, j: int, position) -> float:
    category = spec.categories[chair_track.category]
    seats = category.seats or ((category.seat,) if category.seat else ())
    c, s = math.cos(chair_track.yaw[j]), math.sin(chair_track.yaw[j])
    best = min(seats, key=lambda seat: math.hypot(chair_track.positions[j, 0] + c * seat.offset[0] - s * seat.offset[1]
                                                  - position[0],
                                                  chair_track.positions[j, 1] + s * seat.offset[0] + c * seat.offset[1]
                                                  - position[1]))
    return best.height + float(chair_track.positions[j, 2])


def measure(glb: Glb, animation, spec) -> dict[str, list[float]]:
    """Every measure's values over the characters of a .glb made from ``animation`` (``app.animation.animate``'s
    samples of the snippet) in ``spec``'s venue: a list per measure (one value per sample or per step)."""
    out: dict[str, list[float]] = {k: [] for k in ("pelvis", "sitting_feet", "standing_feet", "walking_support",
                                                  "slide", "holding", "lowest_joint", "facing",
                                                  "upright_hips", "foot_speed")}
    fps = (len(animation.times) - 1) / (animation.times[-1] - animation.times[0])
    settle = int(round(SETTLE * fps))
    items = {i: t for i, t in animation.tracks.items() if t.kind != "character"}
    item_positions = {}
    for character in glb.characters():
        times, joints = glb.joints(character)
        assert len(times) == len(animation.times) and np.allclose(times, animation.times, atol=1e-4)
        track = animation.tracks[character]
        visible = np.asarray(track.visible, bool)
        names = list(joints)
        stack = np.stack([joints[n] for n in names], axis=1)
        floor = track.positions[:, 2]  # the floor under the character (0 in the shipped venues)
        out["lowest_joint"].append(float((stack[visible, :, 2] - floor[visible, None]).min()))
        feet = np.stack([joints["rightToes"], joints["leftToes"]], axis=1)
        foot_height = feet[..., 2] - floor[:, None]
        lower = foot_height.min(axis=1)
        seated = np.array([a == "seat" for a in track.anchors]) & visible
        lying = np.zeros(len(times), bool) if track.recline is None else np.nan_to_num(track.recline) > 0
        walking = np.array([label == "walking" for label in track.labels]) & visible & ~seated & ~lying
        sat = _inner(seated, settle)
        for j in np.flatnonzero(sat):
            chair = animation.tracks[track.parent[j]]
            out["pelvis"].append(float(joints["hips"][j, 2] - _seat_height(spec, chair, j, track.positions[j])))
            out["sitting_feet"].append(float(lower[j]))
            across = joints["leftUpperLeg"][j, :2] - joints["rightUpperLeg"][j, :2]
            yaw = math.atan2(-across[0], across[1])
            out["facing"].append(abs(math.remainder(yaw - float(chair.yaw[j]), 2 * math.pi)))
        standing = _inner(visible & ~seated & ~lying & ~walking, settle)
        out["standing_feet"] += [float(v) for v in lower[standing]]
        out["upright_hips"] += [float(v) for v in (joints["hips"][:, 2] - floor)[standing | walking]]
        if walking.any():
            out["walking_support"].append(float(np.mean(lower[walking] <= FOOT_ON_FLOOR)))
        for f in range(2):
            contact = walking & (foot_height[:, f] <= CONTACT)
            for j, k in _runs(contact):
                if k > j:
                    out["slide"].append(float(np.linalg.norm(feet[j:k + 1, f, :2] - feet[j, f, :2], axis=1).max()))
        hands = np.stack([joints["rightHand"], joints["leftHand"]], axis=1)
        for item_id, item in items.items():
            held = np.array([p == character and a == "hand" for p, a in zip(item.parent, item.anchors, strict=True)])
            held &= visible & np.asarray(item.visible, bool)
            if not held.any():
                continue
            if item_id not in item_positions:
                item_positions[item_id] = glb.node_track(item_id)[1]
            gap = np.linalg.norm(hands - item_positions[item_id][:, None], axis=2).min(axis=1)
            out["holding"] += [float(g) for g in gap[held]]
    out["foot_speed"] = [swing["speed"] / swing["pace"] for swing in swings(glb, animation)]
    return out


def swings(glb: Glb, animation) -> list[dict]:
    """Every swing of a foot over the characters of a .glb (``measure``'s ``animation``): the character, the foot,
    the time of the sample it moves fastest over (its start), that speed over the floor (m/s, the foot joint read
    from the file) and the walker's pace then (m/s, as ``measure``'s ``foot_speed`` says), while the character is
    upright (not seated, lying or hidden)."""
    out = []
    for character in glb.characters():
        times, joints = glb.joints(character)
        track = animation.tracks[character]
        visible = np.asarray(track.visible, bool)
        seated = np.array([a == "seat" for a in track.anchors])
        lying = np.zeros(len(times), bool) if track.recline is None else np.nan_to_num(track.recline) > 0
        upright = visible & ~seated & ~lying
        both = upright[:-1] & upright[1:]  # the sample intervals judged
        dt = np.diff(times)
        hips = np.linalg.norm(np.diff(joints["hips"][:, :2], axis=0), axis=1) / dt
        # the walker's pace about a sample: its hips' highest speed within half a second either side (a step: a foot
        # closing beside the other as the walker stops swings while the hips slow down)
        window = max(1, int(round(PACE_WINDOW / float(np.median(dt)))))
        moving = np.where(both, hips, 0.0)
        pace = np.max(np.lib.stride_tricks.sliding_window_view(np.pad(moving, window), 2 * window + 1), axis=1)
        pace = np.maximum(pace, SLOW_WALK)
        for foot in ("rightFoot", "leftFoot"):
            speed = np.linalg.norm(np.diff(joints[foot][:, :2], axis=0), axis=1) / dt
            for j, k in _runs(both & (speed > MOVES)):
                i = j + int(np.argmax(speed[j:k + 1] / pace[j:k + 1]))
                out.append({"character": character, "foot": foot, "time": round(float(times[i]), 4),
                            "speed": float(speed[i]), "pace": float(pace[i])})
    return out


def summary(values: dict[str, list[float]]) -> dict[str, dict]:
    """Count, worst, 95th percentile and median of each measure (worst: the largest distance from the ideal, or
    the lowest for ``lowest_joint``, ``walking_support`` and ``upright_hips``)."""
    out = {}
    for name, v in values.items():
        a = np.asarray(v, dtype=float)
        if not len(a):
            out[name] = {"count": 0}
            continue
        low = name in ("lowest_joint", "walking_support", "upright_hips")
        magnitude = a if low else np.abs(a)
        out[name] = {"count": int(len(a)), "worst": round(float(magnitude.min() if low else magnitude.max()), 4),
                     "p95": round(float(np.percentile(magnitude, 5 if low else 95)), 4),
                     "median": round(float(np.median(magnitude)), 4)}
    return out
