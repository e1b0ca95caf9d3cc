"""app.export.skeleton: the humanoid bones and their hierarchy, rigs sized from the spec's character geometry,
forward kinematics, the postures of the shipped serve-food snippet (sitting on the seat, walking with planted
feet, holding at the item) and the skinned body mesh."""

import math
from dataclasses import replace

import numpy as np
import pytest

from app.animation import animate
from app.export import gltf
from app.export import skeleton as sk
from dsl.geometry import Anchor
from dsl.spec import load_spec
from snippet.io import read_snippet

VRM_REQUIRED = {"hips", "spine", "chest", "neck", "head", "leftUpperArm", "leftLowerArm", "leftHand",
                "rightUpperArm", "rightLowerArm", "rightHand", "leftUpperLeg", "leftLowerLeg", "leftFoot",
                "rightUpperLeg", "rightLowerLeg", "rightFoot"}


@pytest.fixture(scope="module")
def restaurant():
    return load_spec("specs/restaurant.yaml")


@pytest.fixture(scope="module")
def serve_food(restaurant):
    snippet = read_snippet("tests/data/serve-food-posed.json")
    animation = animate(snippet, restaurant)
    return snippet, restaurant, animation, sk.motions(snippet, restaurant, animation)


def test_bones_are_the_vrm_humanoid_names_parents_first():
    assert VRM_REQUIRED <= set(sk.BONES) and len(set(sk.BONES)) == len(sk.BONES)
    assert len(sk.PARENTS) == len(sk.BONES) and sk.PARENTS[0] == -1 and sk.BONES[0] == "hips"
    assert all(0 <= p < j for j, p in enumerate(sk.PARENTS) if j)
    named = {sk.BONES[j]: sk.BONES[p] for j, p in enumerate(sk.PARENTS) if p >= 0}
    assert named["leftLowerArm"] == "leftUpperArm" and named["rightFoot"] == "rightLowerLeg"
    assert named["head"] == "neck" and named["leftUpperLeg"] == "hips" and named["rightShoulder"] == "chest"


def test_the_rest_pose_is_a_t_pose_facing_forward(restaurant):
    rig = sk.rig_for(restaurant, "customer")
    rest = rig.rest
    i = sk.INDEX
    # arms straight out sideways at one height, left on +y
    arm = rest[[i["leftUpperArm"], i["leftLowerArm"], i["leftHand"]]]
    assert np.ptp(arm[:, 2]) < 1e-9 and np.ptp(arm[:, 0]) < 1e-9 and np.all(np.diff(arm[:, 1]) > 0)
    right = rest[[i["rightUpperArm"], i["rightLowerArm"], i["rightHand"]]]
    assert np.all(np.diff(right[:, 1]) < 0)
    # legs straight down, toes ahead (+x) on the floor, the head under the spec's head anchor
    leg = rest[[i["leftUpperLeg"], i["leftLowerLeg"], i["leftFoot"]]]
    assert np.ptp(leg[:, :2], axis=0).max() < 1e-9 and np.all(np.diff(leg[:, 2]) < 0)
    assert rest[i["leftToes"], 0] > 0.05 and rest[i["leftToes"], 2] == pytest.approx(sk.SOLE)
    assert rest[i["head"], 2] < restaurant.categories["customer"].head.height < rest[i["head"], 2] + 0.15


def test_the_rig_is_sized_from_the_character_geometry(restaurant):
    base = sk.rig_for(restaurant, "customer")
    customer = restaurant.categories["customer"]
    tall = replace(customer, head=Anchor(1.8, (0.05, 0.0)))
    taller = sk.rig_for(replace(restaurant, categories={**restaurant.categories, "customer": tall}), "customer")
    assert taller.stature == pytest.approx(1.9) and base.stature == pytest.approx(1.7)
    assert taller.rest[0, 2] / base.rest[0, 2] == pytest.approx(1.9 / 1.7)
    # a hand anchor far ahead makes the arms long enough to reach it with the elbow bent
    far = replace(customer, hands=(Anchor(1.0, (0.6, -0.15)), Anchor(1.0, (0.6, 0.15))))
    reaching = sk.rig_for(replace(restaurant, categories={**restaurant.categories, "customer": far}), "customer")
    arm = reaching.length("rightUpperArm") + reaching.length("rightLowerArm")
    shoulder = reaching.rest[sk.INDEX["rightUpperArm"]]
    assert arm > base.length("rightUpperArm") + base.length("rightLowerArm")
    assert math.dist(shoulder, (0.6, -0.15, 1.0)) <= 0.9 * arm + 1e-9
    # a bar stool's seat makes the legs long enough for the sitter's feet to reach the floor
    bar = load_spec("examples/venues/cocktail-bar.yaml")
    guest = sk.rig_for(bar, "guest")
    leg = guest.length("leftUpperLeg") + guest.length("leftLowerLeg")
    stool = max(seat.height for c in bar.categories.values() for seat in c.seats)
    assert stool - guest.rest[sk.INDEX["leftFoot"], 2] < sk.REACH * leg
    with pytest.raises(ValueError, match="not a character"):
        sk.rig_for(restaurant, "chair")


def test_forward_kinematics_turns_children_with_their_parents(restaurant):
    rig = sk.rig_for(restaurant, "waiter")
    n, j = 2, len(sk.BONES)
    rotations = np.zeros((n, j, 4))
    rotations[..., 3] = 1.0
    rotations[1, 0] = (0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4))  # the hips turned a quarter left
    root = np.array([[0.0, 0.0, rig.rest[0, 2]], [1.0, 2.0, rig.rest[0, 2]]])
    motion = sk.Motion("w", rig, np.array([0.0, 1.0]), root, rotations, np.ones(n, bool), ())
    joints = sk.world_joints(motion)
    assert np.allclose(joints[0], rig.rest)  # at rest, every head where the rig has it
    hand = rig.rest[sk.INDEX["leftHand"]]
    # turned by 90° about +z: the left hand (out on +y) points backwards (-x), the whole moved by (1, 2)
    assert np.allclose(joints[1, sk.INDEX["leftHand"]], (1.0 - hand[1], 2.0 + hand[0], hand[2]))
    matrices = sk.world_matrices(motion)
    assert np.allclose(matrices[1, sk.INDEX["leftFoot"], :3, :3], sk.quat_to_matrix(rotations[1, 0]))
    # a bent elbow moves the hand and not the shoulder
    rotations[0, sk.INDEX["leftLowerArm"]] = (0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4))
    bent = sk.world_joints(motion)[0]
    assert np.allclose(bent[sk.INDEX["leftLowerArm"]], rig.rest[sk.INDEX["leftLowerArm"]])
    forearm = rig.length("leftLowerArm")
    assert np.allclose(bent[sk.INDEX["leftHand"]], rig.rest[sk.INDEX["leftLowerArm"]] + (-forearm, 0, 0))


def test_quaternions_round_trip():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    m = sk.quat_to_matrix(q)
    assert np.allclose(m @ np.swapaxes(m, 1, 2), np.eye(3), atol=1e-12)
    back = sk.matrix_to_quat(m)
    assert np.allclose(np.abs(np.sum(back * q, axis=1)), 1.0)


def _feet(joints):
    return joints[:, [sk.INDEX["rightToes"], sk.INDEX["leftToes"]]]


def test_sitters_sit_on_the_seat_with_their_feet_on_the_floor(serve_food):
    snippet, spec, animation, moved = serve_food
    seat = spec.categories["chair"].seat.height
    for cid in ("customer1", "customer2"):
        motion, track = moved[cid], animation.tracks[cid]
        seated = np.array([a == "seat" for a in track.anchors])
        inner = seated & (sk._ramped(seated, 10) >= 1.0)  # sat down (not sitting down or getting up)
        assert inner.sum() > 100
        joints = sk.world_joints(motion)
        assert np.abs(motion.root[inner, 2] - seat).max() < 0.03
        assert np.abs(_feet(joints)[inner, :, 2]).max() < 0.02
        # knees bent: the knee ahead of the hips, the ankle under the knee or ahead of it
        fwd = np.stack([np.cos(track.yaw), np.sin(track.yaw)], axis=1)
        knee = joints[:, sk.INDEX["leftLowerLeg"], :2] - motion.root[:, :2]
        assert np.all(np.sum(knee * fwd, axis=1)[inner] > 0.3)
        # facing the chair's front
        chair = animation.tracks[track.parent[np.flatnonzero(inner)[0]]]
        hips_yaw = np.array([math.atan2(m[1, 0], m[0, 0]) for m in sk.quat_to_matrix(motion.rotations[inner, 0])])
        assert np.abs(sk._wrap(hips_yaw - chair.yaw[inner])).max() < 1e-6


def test_walkers_plant_their_feet(serve_food):
    snippet, spec, animation, moved = serve_food
    motion = moved["waitress"]
    joints = sk.world_joints(motion)
    feet = _feet(joints)
    walking = np.array([label == "walking" for label in animation.tracks["waitress"].labels])
    assert walking.sum() > 100
    steps = 0
    for f in range(2):
        z = feet[:, f, 2]
        down = z < sk.SOLE + 0.005
        assert down[walking].mean() > 0.4 and (~down[walking]).any()  # a stance and a swing
        # over every stance (a run of samples with the foot down), it stays put
        j = 0
        while j < len(z):
            if walking[j] and down[j]:
                k = j
                while k + 1 < len(z) and down[k + 1] and walking[k + 1]:
                    k += 1
                slide = np.linalg.norm(feet[j:k + 1, f, :2] - feet[j, f, :2], axis=1).max()
                assert slide < 0.02, (f, j, k, slide)
                steps += 1
                j = k + 1
            else:
                j += 1
    assert steps > 10
    # a step about every half metre walked (the gait's step length follows the walk's speed, 0.25-0.6 m)
    swings = sum(int(np.sum(np.diff((feet[:, f, 2] >= sk.SOLE + 0.005).astype(int)) == 1)) for f in range(2))
    path = np.linalg.norm(np.diff(animation.tracks["waitress"].positions[:, :2], axis=0), axis=1)[walking[1:]].sum()
    assert 0.25 < path / swings < 0.8
    assert joints[..., 2].min() >= 0.0


def test_the_holding_hand_is_at_the_item(serve_food):
    snippet, spec, animation, moved = serve_food
    joints = sk.world_joints(moved["waitress"])
    hands = joints[:, [sk.INDEX["rightHand"], sk.INDEX["leftHand"]]]
    held = 0
    for item in ("plate1", "plate2"):
        track = animation.tracks[item]
        holding = np.array([p == "waitress" and a == "hand" for p, a in zip(track.parent, track.anchors,
                                                                              strict=True)])
        gap = np.linalg.norm(hands - track.positions[:, None], axis=2).min(axis=1)
        assert holding.sum() > 50 and gap[holding].max() < 0.03
        held += holding.sum()
    assert held > 200


def test_statuses_become_spans_and_postures_are_deterministic(serve_food):
    snippet, spec, animation, moved = serve_food
    spans = moved["customer1"].statuses
    assert [s for s, _, _ in spans].count("eating") >= 1 and spans == tuple(sorted(spans, key=lambda s: (s[1], s[0])))
    assert all(start <= end for _, start, end in spans)
    again = sk.motions(snippet, spec, animation)
    for cid, motion in moved.items():
        assert np.array_equal(motion.rotations, again[cid].rotations) and np.array_equal(motion.root, again[cid].root)
        assert np.allclose(np.linalg.norm(motion.rotations, axis=2), 1.0)


def test_the_eating_arm_cycles(serve_food):
    """customer1 eats from about 10 s to 22 s: its right hand goes up to the mouth and down again; talking to the
    waitress before, it makes a small gesture."""
    snippet, spec, animation, moved = serve_food
    motion = moved["customer1"]
    joints = sk.world_joints(motion)
    (start, end), = [(s, e) for name, s, e in motion.statuses if name == "eating"][:1]
    during = (motion.times > start + 1) & (motion.times < end - 1)
    talking = (motion.times > 3.5) & (motion.times < 6.5)  # keyframe 2: customer1 talks to the waitress
    hand = joints[:, sk.INDEX["rightHand"], 2]
    assert np.ptp(hand[during]) > 0.25 and 0.02 < np.ptp(hand[talking]) < 0.12


def test_keyframes_alone_are_posed_too(restaurant):
    snippet = read_snippet("tests/data/serve-food-posed.json")
    samples = gltf.keyframe_samples(snippet, spec=restaurant)
    moved = sk.motions(snippet, restaurant, samples)
    motion = moved["customer1"]
    assert len(motion.times) == len(snippet.keyframes)
    assert np.abs(motion.root[:, 2] - restaurant.categories["chair"].seat.height).max() < 0.03


def test_the_body_mesh_is_skinned_to_the_rig(restaurant):
    rig = sk.rig_for(restaurant, "customer")
    mesh = sk.body_mesh(rig)
    assert mesh.positions.shape == mesh.normals.shape and mesh.joints.shape == mesh.weights.shape == (
        len(mesh.positions), 4)
    assert np.allclose(mesh.weights.sum(axis=1), 1.0) and mesh.weights.min() >= 0
    assert mesh.joints.max() < len(sk.BONES) and len(mesh.indices) % 3 == 0 and mesh.indices.max() < len(mesh.positions)
    assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1.0)
    # every bone moves some vertices; the body stands on the floor and reaches the top of the head
    assert set(np.unique(mesh.joints[mesh.weights > 0])) == set(range(len(sk.BONES)))
    assert mesh.positions[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    assert mesh.positions[:, 2].max() == pytest.approx(rig.stature, abs=0.02)
    # closed: every edge of the triangles is shared by exactly two of them
    tri = mesh.indices.reshape(-1, 3).astype(np.int64)
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)
    # outward: the normals of the torso's ring point away from the body's axis
    torso = (mesh.joints[:, 0] == sk.INDEX["chest"]) & (mesh.weights[:, 0] == 1.0)
    radial = mesh.positions[torso, :2] - rig.rest[sk.INDEX["chest"], :2]
    assert np.all(np.sum(radial * mesh.normals[torso, :2], axis=1) > 0)


def test_every_gesture_motion_of_the_spec_language_has_a_shape():
    from dsl.spec import DEFAULT_GESTURES, GESTURE_MOTIONS

    assert set(sk.GESTURE_SHAPES) == set(GESTURE_MOTIONS)
    assert all(g.motion in GESTURE_MOTIONS for g in DEFAULT_GESTURES.values())


def test_a_spec_gesture_changes_the_arms(serve_food):
    """`gesture:` on a status replaces the default: eating with the left hand, or not at all."""
    snippet, spec, animation, moved = serve_food
    from dsl.spec import Gesture

    def eating(gesture):
        edges = {**spec.edges, "eating": replace(spec.edges["eating"], gesture=gesture)}
        return sk.motions(snippet, replace(spec, edges=edges), animation)["customer1"]

    (start, end), = [(s, e) for name, s, e in moved["customer1"].statuses if name == "eating"][:1]
    during = (animation.times > start + 1) & (animation.times < end - 1)

    def swing(motion, bone):
        return np.ptp(sk.world_joints(motion)[during, sk.INDEX[bone], 2])

    assert swing(moved["customer1"], "rightHand") > 0.25 and swing(moved["customer1"], "leftHand") < 0.05
    left = eating(Gesture("to mouth", "left", 3.0))
    assert swing(left, "leftHand") > 0.25 and swing(left, "rightHand") < 0.05
    still = eating(Gesture("none"))
    assert swing(still, "leftHand") < 0.05 and swing(still, "rightHand") < 0.05
