"""BVH export (app/export/bvh.py): a small parser written here, independent of the writer, reads the files back and
places every joint by forward kinematics from the channels alone; the joints must land where the motion has them
(within 1 mm), on a hand-made rig with known rotations and on the characters of a real snippet."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from app.export import bvh

# -- an independent reader ---------------------------------------------------------------------------------------


@dataclass
class Joint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str]
    end: np.ndarray | None = None


def parse_bvh(text: str) -> tuple[list[Joint], float, np.ndarray]:
    """The joints (in file order), the frame time and the frames (F, channels) of a BVH text."""
    tokens = text.split()
    pos = 0

    def take(expected: str | None = None) -> str:
        nonlocal pos
        token = tokens[pos]
        pos += 1
        if expected is not None:
            assert token == expected, (expected, token, pos)
        return token

    joints: list[Joint] = []

    def joint(parent: int) -> None:
        name = take()
        index = len(joints)
        take("{")
        take("OFFSET")
        offset = np.array([float(take()) for _ in range(3)])
        take("CHANNELS")
        count = int(take())
        joints.append(Joint(name, parent, offset, [take() for _ in range(count)]))
        while True:
            word = take()
            if word == "}":
                return
            if word == "JOINT":
                joint(index)
            elif word == "End":
                take("Site")
                take("{")
                take("OFFSET")
                joints[index].end = np.array([float(take()) for _ in range(3)])
                take("}")
            else:
                raise AssertionError(f"unexpected {word!r}")

    take("HIERARCHY")
    take("ROOT")
    joint(-1)
    take("MOTION")
    take("Frames:")
    frames = int(take())
    take("Frame")
    take("Time:")
    frame_time = float(take())
    width = sum(len(j.channels) for j in joints)
    values = np.array([float(t) for t in tokens[pos:]])
    assert values.size == frames * width, (values.size, frames, width)
    return joints, frame_time, values.reshape(frames, width)


def _axis(name: str, degrees: float) -> np.ndarray:
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    if name == "X":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if name == "Y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def forward_kinematics(joints: list[Joint], frame: np.ndarray) -> np.ndarray:
    """Each joint's world position (J, 3), y-up, in the file's units: a rotation is the product of its channels'
    turns in the order they are listed, a position channel sets the joint's place in its parent."""
    world_r, world_p = [], []
    column = 0
    for joint in joints:
        local_r = np.eye(3)
        local_p = joint.offset.copy()
        for channel in joint.channels:
            value = frame[column]
            column += 1
            if channel.endswith("position"):
                local_p["XYZ".index(channel[0])] += value
            else:
                local_r = local_r @ _axis(channel[0], value)
        if joint.parent < 0:
            world_r.append(local_r)
            world_p.append(local_p)
        else:
            world_r.append(world_r[joint.parent] @ local_r)
            world_p.append(world_p[joint.parent] + world_r[joint.parent] @ local_p)
    return np.array(world_p)


# -- a hand-made rig: hips, a spine up, a leg down, an arm out to the left ---------------------------------------


@dataclass(frozen=True)
class Rig:
    category: str
    bones: tuple
    parents: tuple
    offsets: np.ndarray


@dataclass(frozen=True)
class Motion:
    id: str
    rig: Rig
    times: np.ndarray
    root: np.ndarray
    rotations: np.ndarray
    visible: np.ndarray
    statuses: tuple = ()


def _quat(axis, degrees) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    half = math.radians(degrees) / 2
    return np.array([*(axis * math.sin(half)), math.cos(half)])


def _matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


RIG = Rig("tester", ("hips", "spine", "head", "leftUpperLeg", "leftLowerLeg", "leftUpperArm"),
          (-1, 0, 1, 0, 3, 1),
          np.array([[0, 0, 0.9], [0, 0, 0.2], [0, 0, 0.5], [0, 0.1, -0.05], [0, 0, -0.45], [0, 0.2, 0.3]]))


def _motion() -> Motion:
    t = np.arange(5) / 20
    rotations = np.tile(np.array([0.0, 0.0, 0.0, 1.0]), (5, 6, 1))
    rotations[:, 0] = [_quat((0, 0, 1), 30 * k) for k in range(5)]  # the body turns (yaw)
    rotations[:, 1] = [_quat((0, 1, 0), 10 * k) for k in range(5)]  # the spine bends forward
    rotations[:, 3] = [_quat((0, 1, 0), -20 * k) for k in range(5)]  # the thigh swings forward
    rotations[:, 4] = [_quat((0, 1, 0), 25 * k) for k in range(5)]  # the knee bends
    rotations[:, 5] = [_quat((1, 0.3, 0.2), 40 * k) for k in range(5)]  # the arm turns about an odd axis
    root = np.array([[0.1 * k, -0.2, 0.9 - 0.02 * k] for k in range(5)])
    return Motion("t1", RIG, t, root, rotations, np.ones(5, dtype=bool))


def _world_joints(motion: Motion) -> np.ndarray:
    """The rig's forward kinematics in the project's z-up frame, written out here for the hand-made rig."""
    out = np.zeros((len(motion.times), len(motion.rig.bones), 3))
    for t in range(len(motion.times)):
        frames = []
        for j, p in enumerate(motion.rig.parents):
            r = _matrix(motion.rotations[t, j])
            if p < 0:
                frames.append((r, motion.root[t]))
            else:
                pr, pp = frames[p]
                frames.append((pr @ r, pp + pr @ motion.rig.offsets[j]))
            out[t, j] = frames[j][1]
    return out


def _z_up_metres(points: np.ndarray) -> np.ndarray:
    points = np.asarray(points) / 100.0
    return np.stack([points[..., 0], -points[..., 2], points[..., 1]], axis=-1)


def test_the_hierarchy_offsets_and_channels():
    joints, frame_time, frames = parse_bvh(bvh.bvh_text(_motion()))
    assert [j.name for j in joints] == ["hips", "spine", "head", "leftUpperArm", "leftUpperLeg", "leftLowerLeg"]
    assert [joints[j.parent].name if j.parent >= 0 else None for j in joints] == [
        None, "hips", "spine", "spine", "hips", "leftUpperLeg"]
    assert joints[0].channels == ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"]
    assert all(j.channels == ["Zrotation", "Xrotation", "Yrotation"] for j in joints[1:])
    # centimetres, y-up: the spine 20 cm up (+Y), the arm 20 cm to the left (-Z) and 30 cm up
    np.testing.assert_allclose(joints[1].offset, [0, 20, 0])
    np.testing.assert_allclose(joints[3].offset, [0, 30, -20])
    np.testing.assert_allclose(joints[0].offset, [0, 0, 0])
    assert joints[2].end is not None and joints[2].end[1] > 0  # the head ends in a site above it
    assert frame_time == pytest.approx(0.05) and frames.shape == (5, 6 + 5 * 3)
    np.testing.assert_allclose(frames[:, :3], _z_up_metres_inverse(_motion().root), atol=1e-4)


def _z_up_metres_inverse(points):
    points = np.asarray(points) * 100.0
    return np.stack([points[..., 0], points[..., 2], -points[..., 1]], axis=-1)


def test_rest_pose_is_all_zero_rotations():
    motion = _motion()
    rest = Motion("rest", RIG, motion.times, motion.root, np.tile([0.0, 0, 0, 1], (5, 6, 1)), motion.visible)
    _, _, frames = parse_bvh(bvh.bvh_text(rest))
    assert np.abs(frames[:, 3:]).max() == 0


def test_joints_by_forward_kinematics_match_the_motion_within_a_millimetre():
    motion = _motion()
    joints, _, frames = parse_bvh(bvh.bvh_text(motion))
    expected = _world_joints(motion)
    order = [RIG.bones.index(j.name) for j in joints]
    for t, frame in enumerate(frames):
        got = _z_up_metres(forward_kinematics(joints, frame))
        error = np.linalg.norm(got - expected[t, order], axis=1).max()
        assert error < 1e-3, (t, error)
    # it could fail: the knee bent the wrong way round is centimetres off
    wrong = Motion("w", RIG, motion.times, motion.root, motion.rotations * [1, -1, 1, 1], motion.visible)
    assert np.linalg.norm(_z_up_metres(forward_kinematics(joints, frames[4])) - _world_joints(wrong)[4, order],
                          axis=1).max() > 0.05


def test_uneven_samples_are_resampled_at_a_fixed_rate():
    motion = _motion()
    uneven = Motion("u", RIG, np.array([0.0, 0.04, 0.1, 0.15, 0.2]), motion.root, motion.rotations, motion.visible)
    joints, frame_time, frames = parse_bvh(bvh.bvh_text(uneven, fps=10))
    assert frame_time == pytest.approx(0.1) and len(frames) == 3
    # the frame at 0.1 s is the sample at 0.1 s
    got = _z_up_metres(forward_kinematics(joints, frames[1]))
    order = [RIG.bones.index(j.name) for j in joints]
    np.testing.assert_allclose(got, _world_joints(uneven)[2, order], atol=1e-3)


def test_same_motion_same_bytes_and_no_360_jumps():
    motion = _motion()
    spin = motion.rotations.copy()
    spin[:, 0] = [_quat((0, 0, 1), 170 + 5 * k) for k in range(5)]  # the yaw crosses 180°
    text = bvh.bvh_text(Motion("s", RIG, motion.times, motion.root, spin, motion.visible))
    assert text == bvh.bvh_text(Motion("s", RIG, motion.times, motion.root, spin, motion.visible))
    _, _, frames = parse_bvh(text)
    np.testing.assert_allclose(np.diff(frames[:, 5]), 5.0, atol=1e-4)  # the yaw (about +Y) goes on past 180°


def test_absent_samples_take_the_nearest_present_pose():
    motion = _motion()
    visible = np.array([False, False, True, True, True])
    joints, _, frames = parse_bvh(bvh.bvh_text(Motion("a", RIG, motion.times, motion.root, motion.rotations,
                                                      visible)))
    np.testing.assert_allclose(frames[0], frames[2])


# -- the characters of a real snippet ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def serve_food_motions():
    from pathlib import Path

    from app.animation import animate
    from app.export import skeleton
    from dsl.spec import load_spec
    from snippet.io import read_snippet

    root = Path(__file__).resolve().parent.parent
    spec = load_spec(root / "specs" / "restaurant.yaml")
    snippet = read_snippet(root / "tests" / "data" / "serve-food-posed.json")
    animation = animate(snippet, spec)
    return skeleton, skeleton.motions(snippet, spec, animation), animation


def test_every_character_of_a_snippet_within_a_millimetre(serve_food_motions):
    skeleton, motions, animation = serve_food_motions
    files = bvh.bvh_files(motions)
    assert sorted(files) == sorted(f"{c}.bvh" for c, t in animation.tracks.items() if t.kind == "character")
    for character, motion in motions.items():
        joints, frame_time, frames = parse_bvh(files[f"{character}.bvh"].decode())
        assert [j.name for j in joints][:5] == ["hips", "spine", "chest", "neck", "head"]
        assert sorted(j.name for j in joints) == sorted(skeleton.BONES)
        assert frame_time == pytest.approx(1 / animation.fps) and len(frames) == len(animation.times)
        expected = skeleton.world_joints(motion)
        order = [motion.rig.bones.index(j.name) for j in joints]
        worst = 0.0
        for t in range(0, len(frames), 7):
            if not motion.visible[t]:
                continue
            got = _z_up_metres(forward_kinematics(joints, frames[t]))
            worst = max(worst, float(np.linalg.norm(got - expected[t, order], axis=1).max()))
        assert worst < 1e-3, (character, worst)
