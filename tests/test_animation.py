"""Animation between keyframes: walks around furniture and each other, leaving and arriving, exact keyframes,
attachments, turning, labels, the problems a walk reports."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from app.animation import animate, compose_pose, relative_pose
from app.check import check_snippet
from constraints import geometry as geo
from dsl.errors import SpecError
from dsl.spec import load_spec, parse_spec
from snippet.errors import UserError
from snippet.io import read_snippet
from snippet.model import CharacterPose, KeyframeDescription, ObjectPose, Snippet

ROOT = Path(__file__).resolve().parent.parent
WALK = ROOT / "tests" / "data" / "restaurant-walk.json"  # written by tests/data/make_restaurant_walk.py


@pytest.fixture(scope="module")
def spec():
    return load_spec(ROOT / "specs" / "restaurant.yaml")


@pytest.fixture(scope="module")
def snippet():
    return read_snippet(WALK)


@pytest.fixture(scope="module")
def animation(snippet, spec):
    return animate(snippet, spec)


def _pose_rows(track) -> np.ndarray:
    return np.column_stack([track.positions, track.yaw, track.head])


def _wrapped(d):
    return np.abs(np.remainder(d + np.pi, 2 * np.pi) - np.pi)


def test_keyframe_times_reproduce_the_keyframe_poses_exactly(snippet, animation):
    assert np.all(np.diff(animation.times) > 0)
    assert len(animation.keyframe_times) == len(snippet.keyframes)
    for k, frame_poses in enumerate(snippet.poses):
        state = animation.at(float(animation.keyframe_times[k]))
        start = animation.keyframe_frames[k]
        for node_id, pose in frame_poses.items():
            yaw = pose.yaw
            assert state[node_id].position == pose.position
            assert state[node_id].yaw == yaw
            assert state[node_id].visible
            track = animation.tracks[node_id]
            # held still for the whole hold
            for i in range(start, start + animation.hold_frames):
                assert tuple(track.positions[i]) == pose.position and track.yaw[i] == yaw


def test_the_walk_goes_around_the_table_not_through_it(spec, snippet, animation):
    waiter = animation.tracks["waiter"]
    table = animation.tracks["table"]
    shape = geo.pose_shape(geo.LocalShape.from_footprint(spec.categories["table"].footprint), _pose_rows(table))
    clearance = geo.distance_xy(shape, waiter.positions[:, 0], waiter.positions[:, 1])
    assert clearance.min() > 0.2  # never inside, and about a body's radius off the edge
    chair = geo.pose_shape(geo.LocalShape.from_footprint(spec.categories["chair"].footprint),
                           _pose_rows(animation.tracks["chair1"]))
    assert geo.distance_xy(chair, waiter.positions[:, 0], waiter.positions[:, 1]).min() > 0.2
    # it did get to the other side: the straight line would have crossed the table
    first, second = animation.keyframe_frames[:2]
    leg = waiter.positions[first:second + 1, :2]
    assert leg[0, 0] < -1 and leg[-1, 0] > 1
    walked = np.hypot(*np.diff(leg, axis=0).T).sum()
    assert 2.8 < walked < 4.5  # a detour, but not a wild one
    assert leg[:, 1].min() < -0.8  # south of the table: the seated customer blocks the north


def test_walking_speed_is_bounded(animation):
    speed = 1.2
    for track in animation.tracks.values():
        if track.kind == "character":
            steps = np.hypot(*np.diff(track.positions[:, :2], axis=0).T)
            assert steps.max() <= speed / animation.fps + 1e-9


def test_held_items_stay_at_the_hand(spec, animation):
    hand = spec.categories["waiter"].hand
    plate = animation.tracks["plate1"]
    held = [i for i, anchor in enumerate(plate.anchors) if anchor == "hand"]
    assert len(held) > 40
    assert {plate.parent[i] for i in held} == {"waiter"}
    waiter = _pose_rows(animation.tracks["waiter"])
    expected = geo.anchor_point(hand, waiter[held])
    assert np.abs(expected - plate.positions[held]).max() < 1e-9
    # the plate was carried, not only held still
    assert np.ptp(plate.positions[held, 0]) > 2.0
    assert all(plate.labels[i] == "held" for i in held)


def test_a_put_down_item_ends_on_the_table_without_jumps(animation):
    plate = animation.tracks["plate1"]
    last = animation.keyframe_frames[2]
    assert plate.parent[last] == "table" and plate.anchors[last] == "top"
    jumps = np.linalg.norm(np.diff(plate.positions, axis=0), axis=1)
    assert jumps.max() < 0.15  # it travels from the hand to the table, it does not teleport
    # passed over near the end of the walk, where the hand is closest to the spot on the table
    second = animation.keyframe_frames[1]
    free = [i for i in range(second, last) if plate.parent[i] != "waiter"]
    assert free and min(free) > (second + last) / 2


def test_the_seated_customer_stays_on_the_seat(spec, animation):
    customer = animation.tracks["customer1"]
    chair = _pose_rows(animation.tracks["chair1"])
    seat = geo.anchor_point(spec.categories["chair"].seat, chair)
    assert np.abs(customer.positions[:, :2] - seat[:, :2]).max() < 1e-9
    assert set(customer.parent) == {"chair1"}


def test_turning_is_bounded_per_frame_and_smooth(animation):
    limit = math.pi / animation.fps  # the default turn rate: half a turn per second
    for track in animation.tracks.values():
        if track.kind != "character":
            continue
        assert _wrapped(np.diff(track.yaw)).max() <= limit + 1e-9
        assert np.abs(np.diff(track.head)).max() <= limit + 1e-9
    # the waiter faces the way it walks while walking
    waiter = animation.tracks["waiter"]
    velocity = np.diff(waiter.positions[:, :2], axis=0)
    fast = np.hypot(*velocity.T) > 0.9 * 1.2 / animation.fps
    heading = np.arctan2(velocity[fast, 1], velocity[fast, 0])
    assert np.median(_wrapped(heading - waiter.yaw[1:][fast])) < math.radians(10)
    assert _wrapped(heading - waiter.yaw[1:][fast]).max() < math.radians(60)


def test_instances_appear_and_disappear_at_their_keyframes(animation):
    menu = animation.tracks["menu1"]
    first, second, third = animation.keyframe_frames
    hold = animation.hold_frames
    assert not menu.visible[:second].any()
    assert menu.visible[second:second + hold].all()
    assert not menu.visible[second + hold:].any()
    assert menu.parent[second] == "table"
    assert all(menu.parent[i] is None for i in np.flatnonzero(~menu.visible))
    assert animation.tracks["waiter"].visible.all()


def test_labels_come_from_statuses_and_motion(animation):
    first, second, third = animation.keyframe_frames
    waiter = animation.tracks["waiter"]
    customer = animation.tracks["customer1"]
    assert waiter.labels[first] == "walking"  # its status in keyframe 0
    assert waiter.labels[second] == "standing"  # no status, not seated
    assert waiter.labels[third] == "standing"
    assert customer.labels[first] == "sitting" and customer.labels[third] == "eating"
    moving = np.hypot(*np.diff(waiter.positions[:, :2], axis=0).T) > 1e-4
    assert moving.sum() > 20
    assert all(waiter.labels[i + 1] == "walking" for i in np.flatnonzero(moving))
    assert animation.tracks["table"].labels[0] == "idle"


def test_animate_is_deterministic(snippet, spec, animation):
    again = animate(snippet, spec)
    assert np.array_equal(again.times, animation.times)
    for node_id, track in animation.tracks.items():
        other = again.tracks[node_id]
        for field in ("positions", "yaw", "head", "visible"):
            assert np.array_equal(getattr(track, field), getattr(other, field))
        assert track.labels == other.labels and track.parent == other.parent


def test_interpolation_between_samples(animation):
    i = int(animation.keyframe_frames[1]) - 5
    t = (animation.times[i] + animation.times[i + 1]) / 2
    waiter = animation.tracks["waiter"]
    state = animation.at(t)["waiter"]
    assert np.allclose(state.position, (waiter.positions[i] + waiter.positions[i + 1]) / 2)
    assert animation.at(-5.0)["waiter"].position == tuple(waiter.positions[0])
    assert animation.at(1e9)["waiter"].position == tuple(waiter.positions[-1])


def test_a_shorter_hold_and_a_faster_walk_give_a_shorter_animation(snippet, spec, animation):
    quick = animate(snippet, spec, hold=0.2, speed=2.0)
    assert quick.duration < animation.duration - 2.0
    assert quick.hold_frames == 4


def test_a_snippet_without_poses_is_a_user_error(snippet, spec):
    with pytest.raises(UserError, match="no poses"):
        animate(replace(snippet, poses=None), spec)


def test_a_snippet_of_another_venue_is_a_user_error(snippet):
    kitchen = load_spec(ROOT / "specs" / "kitchen.yaml")
    with pytest.raises(UserError, match="venue"):
        animate(snippet, kitchen)


def test_a_walk_with_no_free_way_still_arrives():
    # a waiter boxed in by four tables: no free path, so it squeezes through, and still arrives
    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    tables = {f"t{i}": (x, y, yaw) for i, (x, y, yaw) in
              enumerate([(0.0, 0.75, math.pi / 2), (0.0, -0.75, math.pi / 2), (0.75, 0.0, 0.0), (-0.75, 0.0, 0.0)])}
    nodes = [(name, "table") for name in tables] + [("w", "waiter")]
    frames = (KeyframeDescription.build(nodes), KeyframeDescription.build(nodes))
    poses = tuple({**{n: ObjectPose((x, y, 0.0), yaw) for n, (x, y, yaw) in tables.items()},
                   "w": CharacterPose(position, 0.0, 0.0)} for position in ((0.0, 0.0, 0.0), (3.0, 2.0, 0.0)))
    animation = animate(Snippet("serve food", "restaurant", frames, poses), spec)
    track = animation.tracks["w"]
    assert tuple(track.positions[-1]) == (3.0, 2.0, 0.0)
    assert np.hypot(*np.diff(track.positions[:, :2], axis=0).T).max() <= 1.2 / animation.fps + 1e-9


def test_relative_and_composed_poses_are_inverse():
    rng = np.random.default_rng(0)
    parent = rng.normal(size=(20, 5))
    child = rng.normal(size=(20, 5))
    assert np.allclose(compose_pose(parent, relative_pose(parent, child)), child)


def test_a_loose_item_on_a_box_top_rides_on_that_table(spec):
    # no "above" edge: the animation finds the table top the plate rests on (the box's polygon distance)
    nodes = [("t", "table"), ("p", "plate")]
    frames = (KeyframeDescription.build(nodes), KeyframeDescription.build(nodes))
    top = spec.categories["table"].tops["top"].height
    poses = tuple({"t": ObjectPose((x, 0.0, 0.0), 0.0), "p": ObjectPose((x + 0.2, 0.1, top), 0.0)}
                  for x in (0.0, 1.0))
    animation = animate(Snippet("serve food", "restaurant", frames, poses), spec)
    plate = animation.tracks["p"]
    assert set(plate.parent) == {"t"}
    assert np.allclose(plate.positions - animation.tracks["t"].positions, (0.2, 0.1, top))


# -- walkers among walkers ---------------------------------------------------------------------------------------


def _two(start: dict, end: dict, nodes=(("a", "waiter"), ("b", "waiter"))) -> Snippet:
    frame = KeyframeDescription.build(list(nodes))
    return Snippet("serve food", "restaurant", (frame, frame), (start, end))


def _distances(animation, first: str, second: str) -> np.ndarray:
    """Centre distances of two characters over the samples where both are there (the torsos have no offset)."""
    a, b = animation.tracks[first], animation.tracks[second]
    both = a.visible & b.visible
    return np.hypot(*(a.positions[both, :2] - b.positions[both, :2]).T)


def _arrival(track) -> int:
    """The sample of its last step."""
    return int(np.flatnonzero(np.hypot(*np.diff(track.positions[:, :2], axis=0).T) > 1e-4)[-1]) + 1


def _walked(track) -> float:
    return float(np.hypot(*np.diff(track.positions[:, :2], axis=0).T).sum())


def _alone(snippet: Snippet, spec, node_id: str):
    """The character's track in the same snippet without the other characters."""
    keep = [[n.id for n in f.nodes if n.id == node_id or n.category not in ("waiter", "customer")]
            for f in snippet.keyframes]
    frames = tuple(KeyframeDescription.build([(n.id, n.category) for n in f.nodes if n.id in ids])
                   for f, ids in zip(snippet.keyframes, keep, strict=True))
    poses = tuple({i: p for i, p in frame.items() if i in ids} for frame, ids in zip(snippet.poses, keep, strict=True))
    return animate(Snippet(snippet.label, snippet.venue, frames, poses), spec).tracks[node_id]


CROSSING = ({"a": CharacterPose((-1.5, 0.0, 0.0), 0.0), "b": CharacterPose((0.0, -1.5, 0.0), math.pi / 2)},
            {"a": CharacterPose((1.5, 0.0, 0.0), 0.0), "b": CharacterPose((0.0, 1.5, 0.0), math.pi / 2)})


def test_walkers_whose_straight_paths_cross_at_the_same_time_keep_the_clearance(spec):
    # alone, each would walk straight through the middle at the same moment
    snippet = _two(*CROSSING)
    animation = animate(snippet, spec)
    assert check_snippet(snippet, spec, animation).passed
    torsos = 0.2 + 0.2  # the restaurant's torso radii
    assert _distances(animation, "a", "b").min() >= torsos + 0.05 - 1e-9  # the default clearance
    assert animation.clearance == 0.05 and animation.problems == ()
    # one of them gives way: it arrives later than it would alone (it waits), or goes round
    a, b = animation.tracks["a"], animation.tracks["b"]
    gives_way = [_arrival(t) > _arrival(_alone(snippet, spec, i)) + 5 or _walked(t) > 3.05
                 for i, t in (("a", a), ("b", b))]
    assert any(gives_way)
    for track in (a, b):  # and both still arrive exactly, within the speed limit
        assert np.hypot(*np.diff(track.positions[:, :2], axis=0).T).max() <= 1.2 / animation.fps + 1e-9
    assert tuple(a.positions[-1]) == (1.5, 0.0, 0.0) and tuple(b.positions[-1]) == (0.0, 1.5, 0.0)
    # a wider clearance is kept as well
    wide = animate(snippet, spec, clearance=0.4)
    assert _distances(wide, "a", "b").min() >= torsos + 0.4 - 1e-9 and wide.problems == ()


def test_the_spec_sets_the_clearance(spec):
    # `walking: clearance` in the spec is what animate keeps when the caller names none
    text = Path("specs/restaurant.yaml").read_text(encoding="utf-8")
    wide = parse_spec(text + "\nwalking:\n  clearance: 0.4\n", "wide.yaml")
    assert spec.walking_clearance == 0.05 and wide.walking_clearance == 0.4
    snippet = replace(_two(*CROSSING), venue=wide.venue)
    animation = animate(snippet, wide)
    assert animation.clearance == 0.4 and _distances(animation, "a", "b").min() >= 0.2 + 0.2 + 0.4 - 1e-9
    with pytest.raises(SpecError) as info:
        parse_spec(text + "\nwalking:\n  clearance: -1\n", "bad.yaml")
    assert info.value.message.startswith("walking.clearance:")


def test_a_walker_waits_for_another_to_pass(spec):
    # a long walk across the room, and a short one across its path at the same moment: the short one waits
    start = {"a": CharacterPose((-0.8, 0.0, 0.0), 0.0), "b": CharacterPose((0.0, -0.8, 0.0), math.pi / 2)}
    end = {"a": CharacterPose((3.0, 0.0, 0.0), 0.0), "b": CharacterPose((0.0, 0.8, 0.0), math.pi / 2)}
    snippet = _two(start, end)
    animation = animate(snippet, spec)
    assert check_snippet(snippet, spec, animation).passed
    assert _distances(animation, "a", "b").min() >= 0.45 - 1e-9
    a, b = animation.tracks["a"], animation.tracks["b"]
    assert np.array_equal(a.positions, _alone(snippet, spec, "a").positions)  # the long walk goes first, as alone
    assert np.all(np.abs(b.positions[:, 0]) < 1e-9) and _walked(b) < 1.6 + 1e-9  # b goes straight across ...
    assert _arrival(b) > _arrival(_alone(snippet, spec, "b")) + 5  # ... later: it waits for a
    crossing = int(np.flatnonzero(b.positions[:, 1] > 0.0)[0])
    assert a.positions[crossing, 0] > 0.45  # and crosses behind a


def test_walkers_swapping_places_go_round_each_other(spec):
    # head on: each starts where the other is going, so waiting alone cannot do
    start = {"a": CharacterPose((-1.5, 0.0, 0.0), 0.0), "b": CharacterPose((1.5, 0.0, 0.0), math.pi)}
    end = {"a": CharacterPose((1.5, 0.0, 0.0), 0.0), "b": CharacterPose((-1.5, 0.0, 0.0), math.pi)}
    snippet = _two(start, end)
    animation = animate(snippet, spec)
    assert check_snippet(snippet, spec, animation).passed
    assert _distances(animation, "a", "b").min() >= 0.45 - 1e-9 and animation.problems == ()
    sideways = max(np.abs(t.positions[:, 1]).max() for t in animation.tracks.values())
    assert sideways >= 0.2  # somebody steps out of the other's way


def test_a_leaving_character_walks_out_of_the_room(spec):
    # keyframe 1 has a waiter near the east wall holding a plate; keyframe 2 has neither
    hand = spec.categories["waiter"].hand
    waiter = np.array([2.5, 0.5, 0.0, math.pi / 2, 0.0])
    plate = geo.anchor_point(hand, waiter)
    frames = (KeyframeDescription.build([("w", "waiter"), ("p", "plate"), ("t", "table")], [("w", "p", "hold")]),
              KeyframeDescription.build([("t", "table")]))
    poses = ({"w": CharacterPose((2.5, 0.5, 0.0), math.pi / 2, 0.0), "p": ObjectPose(tuple(plate), math.pi / 2),
              "t": ObjectPose((0.0, 0.0, 0.0), 0.0)}, {"t": ObjectPose((0.0, 0.0, 0.0), 0.0)})
    snippet = Snippet("serve food", "restaurant", frames, poses)
    animation = animate(snippet, spec)
    w, p = animation.tracks["w"], animation.tracks["p"]
    first, second = animation.keyframe_frames
    shown = np.flatnonzero(w.visible)
    last = int(shown[-1])
    assert first < last < second  # seen walking out during the transition, not in keyframe 2
    assert not w.visible[last + 1:].any()
    x, y = w.positions[last, :2]
    reach = 0.2  # the restaurant is 8 × 6 m; a standing waiter's torso reaches furthest (the legs are under it)
    door = spec.room.doors[0]  # the front door, 1 m wide in the middle of the south wall: it leaves through it
    assert door.at == (0.0, -3.0)
    assert abs(x - door.at[0]) < door.width / 2 and -3.0 + reach <= y < -3.0 + reach + 0.1, (x, y)
    steps = np.hypot(*np.diff(w.positions[shown, :2], axis=0).T)
    assert steps.max() <= 1.2 / animation.fps + 1e-9  # it walks there: no jump
    assert w.labels[last] == "walking" and w.labels[last + 1] == "absent"
    # the plate goes with it, at its hand, and vanishes with it
    assert np.array_equal(p.visible, w.visible)
    assert np.abs(geo.anchor_point(hand, _pose_rows(w)[shown]) - p.positions[shown]).max() < 1e-9
    assert check_snippet(snippet, spec, animation).passed


def test_an_arriving_character_walks_in_from_the_edge(spec):
    frames = (KeyframeDescription.build([("t", "table")]),
              KeyframeDescription.build([("t", "table"), ("w", "waiter")]))
    poses = ({"t": ObjectPose((0.0, 0.0, 0.0), 0.0)},
             {"t": ObjectPose((0.0, 0.0, 0.0), 0.0), "w": CharacterPose((-0.8, -1.8, 0.0), 0.3, 0.2)})
    animation = animate(Snippet("serve food", "restaurant", frames, poses), spec)
    w = animation.tracks["w"]
    first, second = animation.keyframe_frames
    shown = np.flatnonzero(w.visible)
    assert first < shown[0] < second and np.all(np.diff(shown) == 1)  # there from its entry on
    x, y = w.positions[shown[0], :2]
    door = spec.room.doors[0]  # it comes in through the front door, in the middle of the south wall
    reach = 0.2  # a standing waiter's torso reaches furthest (the legs are under it)
    assert -3.0 + reach <= y < -3.0 + reach + 0.1 and abs(x - door.at[0]) < door.width / 2, (x, y)
    assert w.labels[shown[0]] == "walking"
    assert np.hypot(*np.diff(w.positions[shown, :2], axis=0).T).max() <= 1.2 / animation.fps + 1e-9
    assert tuple(w.positions[second]) == (-0.8, -1.8, 0.0) and w.yaw[second] == 0.3


def test_a_pose_that_cannot_be_reached_clear_is_reported(spec):
    # the boxed-in waiter of test_a_walk_with_no_free_way_still_arrives: it still arrives, and says so
    tables = {f"t{i}": (x, y, yaw) for i, (x, y, yaw) in
              enumerate([(0.0, 0.75, math.pi / 2), (0.0, -0.75, math.pi / 2), (0.75, 0.0, 0.0), (-0.75, 0.0, 0.0)])}
    nodes = [(name, "table") for name in tables] + [("w", "waiter")]
    frames = (KeyframeDescription.build(nodes), KeyframeDescription.build(nodes))
    poses = tuple({**{n: ObjectPose((x, y, 0.0), yaw) for n, (x, y, yaw) in tables.items()},
                   "w": CharacterPose(position, 0.0, 0.0)} for position in ((0.0, 0.0, 0.0), (3.0, 2.0, 0.0)))
    animation = animate(Snippet("serve food", "restaurant", frames, poses), spec)
    [problem] = animation.problems
    assert problem.character == "w" and problem.transition == 0 and problem.kind == "blocked"
    assert problem.others and problem.others[0] in tables and "squeezes" in problem.why
    assert animation.keyframe_times[0] < problem.time < animation.keyframe_times[1]
    assert str(problem).startswith("w, keyframe 1 → 2, t = ")
    assert problem.to_dict()["kind"] == "blocked"


def test_a_clearance_that_cannot_be_kept_is_reported(spec):
    # a dead end one person wide, between three tables: the two inside cannot swap places without meeting
    tables = {"n": ObjectPose((0.0, 0.65, 0.0), math.pi / 2), "s": ObjectPose((0.0, -0.65, 0.0), math.pi / 2),
              "e": ObjectPose((-1.0, 0.0, 0.0), 0.0)}
    nodes = [(i, "table") for i in tables] + [("a", "waiter"), ("b", "waiter")]
    inner, outer = CharacterPose((-0.35, 0.0, 0.0), 0.0), CharacterPose((0.25, 0.0, 0.0), math.pi)
    snippet = _two({**tables, "a": inner, "b": outer}, {**tables, "a": replace(outer, body=0.0),
                                                       "b": replace(inner, body=math.pi)}, nodes)
    animation = animate(snippet, spec)
    [problem] = animation.problems
    assert problem.kind == "crowded" and {problem.character, *problem.others} == {"a", "b"}
    assert "cannot keep clear" in problem.why and problem.transition == 0
    failure = check_snippet(snippet, spec, animation).failures[0]
    assert failure.kind == "walker-clearance"  # what the checker sees is what was reported
    assert abs(failure.time - problem.time) < 0.3
    with pytest.raises(ValueError, match="clearance"):
        animate(snippet, spec, clearance=-0.1)


def test_walkers_among_walkers_are_deterministic(spec):
    start, end = CROSSING
    nodes = [("a", "waiter"), ("b", "waiter"), ("c", "customer"), ("t", "table")]
    frames = (KeyframeDescription.build(nodes), KeyframeDescription.build(nodes[:2] + nodes[3:]))
    table = ObjectPose((1.2, 1.6, 0.0), 0.3)
    snippet = Snippet("serve food", "restaurant", frames,
                      ({**start, "c": CharacterPose((1.0, 0.5, 0.0), 2.0), "t": table}, {**end, "t": table}))
    first, second = animate(snippet, spec), animate(snippet, spec)
    assert first.times.tobytes() == second.times.tobytes() and first.problems == second.problems
    for node_id, track in first.tracks.items():
        other = second.tracks[node_id]
        for name in ("positions", "yaw", "head", "visible"):
            assert getattr(track, name).tobytes() == getattr(other, name).tobytes()
        assert (track.labels, track.parent, track.anchors) == (other.labels, other.parent, other.anchors)
    assert check_snippet(snippet, spec, first).passed


def test_a_walker_hemmed_in_by_others_lets_them_go_first():
    """Keyframes 10-11 of a generated "prepare cake" (seed 2; the solver's output, kept as it was): three
    chefs at the mixer, chef-4 between the counter and the two others. Its walk is the longest, so it was
    planned first, round where the others stand: 10 cm into the chopping board. It lets them go first and
    waits (planned first, it reports "squeezes 10 cm into chopping-board-7's room")."""
    spec = load_spec("specs/kitchen.yaml")
    snippet = read_snippet(ROOT / "tests" / "data" / "kitchen-hemmed-in.json")
    animation = animate(snippet, spec)
    assert animation.problems == () and check_snippet(snippet, spec, animation).passed
    chef = animation.tracks["chef-4"]
    leaves = int(np.flatnonzero(np.hypot(*(chef.positions[:, :2] - chef.positions[0, :2]).T) > 0.05)[0])
    first = []
    for other in ("chef-12", "chef-15"):
        track = animation.tracks[other]
        apart = _distances(animation, "chef-4", other)
        assert apart.min() >= min(0.45, apart[0]) - 1e-9  # never closer than the clearance, or than at the start
        started = int(np.flatnonzero(np.hypot(*(track.positions[:, :2] - track.positions[0, :2]).T) > 0.05)[0])
        first.append(started < leaves)
    assert any(first)  # who was in its way is on the way first


# -- the space-time search: where no timed way keeps clear ------------------------------------------------------


def _chefs_at_the_counters(sealed: bool) -> Snippet:
    """Two chefs 0.6 m apart in front of a row of five counters along the kitchen's south wall (their torsos
    0.05 m off the counters' fronts) swap places; ``sealed``: two more counters across the way and one at each
    end close them in a box one person wide."""
    counters = {f"counter-{i}": ObjectPose((-1.2 + 0.6 * i, -1.8, 0.0), 0.0) for i in range(5)}
    if sealed:
        for name, x, y in (("counter-n0", -0.3, -0.7), ("counter-n1", 0.3, -0.7), ("counter-w", -0.9, -1.2),
                           ("counter-e", 0.9, -1.2)):
            counters[name] = ObjectPose((x, y, 0.0), 0.0)
    frame = KeyframeDescription.build([(c, "counter") for c in counters] + [("chef-a", "chef"), ("chef-b", "chef")])
    west, east = CharacterPose((-0.3, -1.25, 0.0), -math.pi / 2), CharacterPose((0.3, -1.25, 0.0), -math.pi / 2)
    return Snippet("cook onion soup", "kitchen", (frame, frame),
                   ({**counters, "chef-a": west, "chef-b": east}, {**counters, "chef-a": east, "chef-b": west}))


def test_chefs_swapping_places_at_a_counter_step_out_of_each_others_way():
    """Each chef starts where the other is going, the counters on one side, open floor on the other. The one
    planned first walks straight over; none of the second's ways, however timed, keeps clear of it (before the
    space-time search it walked through it: their torso centres 5 mm apart, reported crowded). It steps back
    into the open floor while the first comes, and goes round behind it."""
    spec = load_spec(ROOT / "specs" / "kitchen.yaml")
    snippet = _chefs_at_the_counters(sealed=False)
    animation = animate(snippet, spec)
    assert animation.problems == () and check_snippet(snippet, spec, animation).passed
    assert _distances(animation, "chef-a", "chef-b").min() >= 0.2 + 0.2 + 0.05 - 0.005  # torsos and clearance
    a, b = animation.tracks["chef-a"], animation.tracks["chef-b"]
    assert max(t.positions[:, 1].max() for t in (a, b)) > -1.25 + 0.4  # somebody left the counters' front
    for track, end in ((a, (0.3, -1.25, 0.0)), (b, (-0.3, -1.25, 0.0))):
        assert tuple(track.positions[-1]) == end and track.positions[:, 1].min() >= -1.25 - 1e-9
        assert np.hypot(*np.diff(track.positions[:, :2], axis=0).T).max() <= 1.2 / animation.fps + 1e-9
        assert _wrapped(np.diff(track.yaw)).max() <= math.pi / animation.fps + 1e-9


def test_chefs_shut_in_one_person_wide_cannot_swap_and_it_is_reported():
    """The same swap closed in a box one person wide: no way exists, in space or in time. The walk keeps what
    it can, and says so; the checker sees the same."""
    spec = load_spec(ROOT / "specs" / "kitchen.yaml")
    snippet = _chefs_at_the_counters(sealed=True)
    animation = animate(snippet, spec)
    [problem] = animation.problems
    assert problem.kind == "crowded" and {problem.character, *problem.others} == {"chef-a", "chef-b"}
    assert "cannot keep clear" in problem.why
    [failure] = check_snippet(snippet, spec, animation).failures
    assert failure.kind == "walker-clearance" and abs(failure.time - problem.time) < 0.3
    for name, end in (("chef-a", (0.3, -1.25, 0.0)), ("chef-b", (-0.3, -1.25, 0.0))):
        assert tuple(animation.tracks[name].positions[-1]) == end  # and they still get there


def test_a_chef_leaves_a_nook_before_another_comes_to_it():
    """Keyframes 14-15 of a generated "cook onion soup" (seed 8; the solver's output, kept as it was in
    tests/data/kitchen-nook-swap.json): chef-22 stands in a nook between a counter and a pot, where chef-9 is
    going; its own pose is on chef-9's way there. Planned second, no timing of its ways keeps clear (before the
    space-time search their torso centres came 0.04 m apart): it walks out of the nook past its pose, waits
    there while chef-9 goes by, and comes back."""
    spec = load_spec(ROOT / "specs" / "kitchen.yaml")
    snippet = read_snippet(ROOT / "tests" / "data" / "kitchen-nook-swap.json")
    animation = animate(snippet, spec)
    assert animation.problems == () and check_snippet(snippet, spec, animation).passed
    assert _distances(animation, "chef-9", "chef-22").min() >= 0.45 - 0.005
    chef = animation.tracks["chef-22"]
    end = snippet.poses[1]["chef-22"].position
    assert tuple(chef.positions[-1]) == end
    assert chef.positions[:, 0].min() < end[0] - 0.3  # it waits on beyond its pose, out of chef-9's way
    assert np.hypot(*np.diff(chef.positions[:, :2], axis=0).T).max() <= 1.2 / animation.fps + 1e-9


def test_a_chef_stepping_a_little_steps_out_of_the_way_and_back():
    """Keyframes 2-3 of the reference cook-onion-soup instantiated with seed 0 (the solver's output, kept as it
    was in tests/data/kitchen-step-aside.json): chef1 walks out of a corner between a dish dispenser and a pot,
    past chef2, who only shifts 5 cm. Waiting cannot let chef1 by (before the space-time search their torso
    centres came 0.18 m apart): chef2 steps out of its way and back."""
    spec = load_spec(ROOT / "specs" / "kitchen.yaml")
    snippet = read_snippet(ROOT / "tests" / "data" / "kitchen-step-aside.json")
    animation = animate(snippet, spec)
    assert animation.problems == () and check_snippet(snippet, spec, animation).passed
    apart = _distances(animation, "chef1", "chef2")
    assert apart.min() >= apart[0] - 0.005  # never closer than where both keyframes have them (0.42 m)
    chef = animation.tracks["chef2"]
    start, end = snippet.poses[0]["chef2"].position, snippet.poses[1]["chef2"].position
    assert math.dist(start, end) < 0.1 and tuple(chef.positions[-1]) == end
    assert np.hypot(*(chef.positions[:, :2] - start[:2]).T).max() > 0.2  # out of the way
    assert "walking" in chef.labels


def test_a_chef_standing_in_the_way_steps_aside_and_comes_back():
    """Keyframes 5-6 of a generated "cook onion soup" (seed 9; the solver's output, kept as it was in
    tests/data/kitchen-make-way.json): chef-12 crosses the kitchen to a corner between a counter, a pot and
    the wall, and chef-9 stands at the only way in for both keyframes. Planned round chef-9 as furniture, the
    walk squeezed 12 cm into counter-2 (reported blocked; the checker saw the same). Now chef-9 steps out of
    the way while chef-12 goes by, and comes back to its pose."""
    spec = load_spec(ROOT / "specs" / "kitchen.yaml")
    snippet = read_snippet(ROOT / "tests" / "data" / "kitchen-make-way.json")
    animation = animate(snippet, spec)
    assert animation.problems == () and check_snippet(snippet, spec, animation).passed
    assert _distances(animation, "chef-9", "chef-12").min() >= 0.45 - 0.005  # torsos and clearance
    chef = animation.tracks["chef-9"]
    here = snippet.poses[0]["chef-9"].position
    assert snippet.poses[1]["chef-9"].position == here and tuple(chef.positions[-1]) == here
    assert np.hypot(*(chef.positions[:, :2] - here[:2]).T).max() > 0.3 and "walking" in chef.labels
    assert np.hypot(*np.diff(chef.positions[:, :2], axis=0).T).max() <= 1.2 / animation.fps + 1e-9


def test_turning_by_a_chair_turns_about_the_knees():
    """Keyframes 11-12 of a generated "barber service" (seed 3; tests/data/barber-turn-by-a-chair.json):
    barber-1 stands with its knees (the legs band, 5 cm forward of its centre) 2 mm from a waiting chair and
    turns toward the chair's side to walk off. Turned on the spot, its knees swung 1.7 cm into the chair's
    seat (the checker's walker-collision; the walk's own test, yaw-blind, saw nothing). It turns about its
    knees instead, near its ends: clear all the way, and still where the keyframes have it."""
    spec = load_spec(ROOT / "specs" / "barber.yaml")
    snippet = read_snippet(ROOT / "tests" / "data" / "barber-turn-by-a-chair.json")
    animation = animate(snippet, spec)
    assert animation.problems == () and check_snippet(snippet, spec, animation).passed
    barber = animation.tracks["barber-1"]
    start, end = snippet.poses[0]["barber-1"].position, snippet.poses[1]["barber-1"].position
    assert tuple(barber.positions[0]) == start and tuple(barber.positions[-1]) == end
    assert np.hypot(*np.diff(barber.positions[:, :2], axis=0).T).max() <= 1.2 / animation.fps + 1e-9


def test_a_short_shift_that_would_graze_a_chair_walks_round_it():
    """Keyframes 13-14 of a generated "barber service" (seed 5; tests/data/barber-step-along-a-chair.json):
    barber-14 stands 0.5 cm off the barber chair's back and shifts 17 cm along it, under the walking ``step``.
    Stepped over straight, its torso went 1.4 cm into the chair's back on the way (the checker's
    walker-collision). It walks the way round instead: clear all the way, and still where the keyframes have it."""
    spec = load_spec(ROOT / "specs" / "barber.yaml")
    snippet = read_snippet(ROOT / "tests" / "data" / "barber-step-along-a-chair.json")
    start, end = (np.array(frame["barber-14"].position) for frame in snippet.poses)
    assert np.hypot(*(end - start)[:2]) < 0.25  # a short shift: a step, were it not for the chair
    animation = animate(snippet, spec)
    assert animation.problems == () and check_snippet(snippet, spec, animation).passed
    barber = animation.tracks["barber-14"]
    assert np.allclose(barber.positions[0], start) and np.allclose(barber.positions[-1], end)
    # not the straight line between its ends: round the chair's back
    d = end[:2] - start[:2]
    rel = barber.positions[:, :2] - start[:2]
    off = np.abs(d[0] * rel[:, 1] - d[1] * rel[:, 0]) / np.hypot(*d)
    assert off.max() > 0.005
    assert np.hypot(*np.diff(barber.positions[:, :2], axis=0).T).max() <= 1.2 / animation.fps + 1e-9


def _walking(animation, who: str) -> np.ndarray:
    track = animation.tracks[who]
    return np.array([label == "walking" for label in track.labels]) & track.visible


def _apart(animation, first: str, second: str, rows) -> np.ndarray:
    """Centre distances of two characters at ``rows`` (the torsos have no offset)."""
    return np.hypot(*(animation.tracks[first].positions[rows, :2] - animation.tracks[second].positions[rows, :2]).T)


def _band_depth(spec, animation, who: str, band: str, other: str, other_band: str, rows) -> np.ndarray:
    """How deep ``who``'s band goes into ``other``'s band at each of ``rows`` (0 apart), measured as the check
    poses them (shapely)."""
    from app.check import penetration_depth, pose_footprint

    def posed(node_id, name, row):
        track = animation.tracks[node_id]
        b = next(b for b in spec.categories[track.category].bands if b.name == name)
        x, y, z = track.positions[row]
        return pose_footprint(b.footprint, x, y, track.yaw[row], z + b.low, z + b.high, name)

    return np.array([penetration_depth(posed(who, band, r), posed(other, other_band, r)) for r in rows])


def _passing_fixture(venue: str, name: str, spec=None):
    """The spec (the shipped venue's, or ``spec``), the snippet of ``tests/data/<name>.json`` and its animation,
    which the check must pass."""
    spec = spec if spec is not None else load_spec(ROOT / "specs" / f"{venue}.yaml")
    snippet = read_snippet(ROOT / "tests" / "data" / f"{name}.json")
    animation = animate(snippet, spec)
    assert check_snippet(snippet, spec, animation).passed
    return spec, snippet, animation


def test_the_turn_at_a_walks_start_keeps_off_a_seated_guest():
    """Keyframes 4-5 of a generated "take orders" (seed 2; tests/data/restaurant-pivot-by-a-guest.json):
    waiter-8 stands 41 cm from seated customer-2 (inside the 45 cm of torsos and clearance) and turns to walk
    away. Turning about its knees near the walk's start (the pivot, which read only the furniture) moved its
    torso 2.3 cm into the customer's (the checker's walker-clearance, 0.377 m apart). The pivot now weighs the
    characters standing still as well: no closer to the customer than the keyframe has it, less the check's
    tolerance."""
    spec, snippet, animation = _passing_fixture("restaurant", "restaurant-pivot-by-a-guest")
    rows = np.flatnonzero(_walking(animation, "waiter-8"))
    assert len(rows) and _apart(animation, "waiter-8", "customer-2", rows).min() >= 0.4 - 0.01  # torsos 0.2 m each


def test_a_walk_that_ends_close_to_a_guest_keeps_off_a_chair_back_on_the_way():
    """Keyframes 12-13 of a generated "serve wine" (seed 2; tests/data/restaurant-past-a-chair-back.json):
    waiter-14 starts between two seated customers, 4.8 cm inside customer-12's torsos-and-clearance. The walk
    used to be allowed as deep into anything as its ends went into something, and its way passed 1.6 cm into
    the back of chair-8 (customer-12's chair), which its ends keep clear of (the checker's walker-collision).
    Each obstacle now has its own allowance, as the check judges each pair: the chair's back none, and the
    clearance to the customers gives way first where there is no room for both."""
    spec, snippet, animation = _passing_fixture("restaurant", "restaurant-past-a-chair-back")
    rows = np.flatnonzero(_walking(animation, "waiter-14"))
    assert len(rows) and _band_depth(spec, animation, "waiter-14", "torso", "chair-8", "back", rows).max() <= 0.01
    assert all(p.kind != "blocked" for p in animation.problems)  # what it gave up is clearance, not room


def test_in_a_pocket_behind_a_chair_the_clearance_gives_way_before_the_chair():
    """Keyframes 2-3 of a generated "barber service" (seed 1; tests/data/barber-pocket-behind-the-chair.json):
    barber-8 walks to a pocket between the barber chair's back and customer-1 seated on a waiting chair, 0.2 cm
    off the back and 41 cm from the customer. The way in kept the 5 cm clearance from the customer as firmly as
    the chair's room and went 2.2 cm into the chair's back (the checker's walker-collision). The clearance is
    kept where there is room for it: here the way in passes nearer the customer (never overlapping its torso by
    more than the check's tolerance) and keeps off the chair's back."""
    spec, snippet, animation = _passing_fixture("barber", "barber-pocket-behind-the-chair")
    rows = np.flatnonzero(_walking(animation, "barber-8"))
    assert len(rows) and _band_depth(spec, animation, "barber-8", "torso", "barber-chair-3", "back", rows).max() <= 0.01
    assert _apart(animation, "barber-8", "customer-1", rows).min() >= 0.4 - 0.01
    track = animation.tracks["barber-8"]
    assert tuple(track.positions[0]) == snippet.poses[0]["barber-8"].position
    assert tuple(track.positions[-1]) == snippet.poses[1]["barber-8"].position


def test_a_turn_on_the_spot_beside_a_chair_goes_the_other_way_round():
    """Keyframes 15-16 of a generated "serve wine" (seed 2; tests/data/restaurant-turn-away-from-a-chair.json):
    waiter-14 stands pouring with chair-1's seat beside it and turns 2.8 rad on the spot to walk away. The
    shorter way round swung its legs 4.4 cm into the seat (labelled ``pouring``, not ``walking``: the check used
    to judge walking samples only); the longer way round keeps clear, so it turns that way."""
    spec, snippet, animation = _passing_fixture("restaurant", "restaurant-turn-away-from-a-chair")
    track = animation.tracks["waiter-14"]
    rows = np.arange(len(track.labels))
    assert _band_depth(spec, animation, "waiter-14", "legs", "chair-1", "seat", rows).max() <= 0.01
    turned = np.diff(np.unwrap(track.yaw[: int(np.flatnonzero(_walking(animation, "waiter-14"))[0])]))
    assert turned.sum() < -math.pi / 2  # clockwise; the shorter way round (2.8 rad) is anticlockwise


def _dinner_room(folder: Path, x: float, y: float):
    """The restaurant spec in a dinner service's room (benchmarks/dinner_service.py: x by y metres, its door in
    the middle of the south wall)."""
    path = folder / f"restaurant-{x:g}-by-{y:g}.yaml"
    path.write_text("format: activity-snippets/spec\nversion: 1\nvenue: restaurant\n"
                    f"extends: {(ROOT / 'specs' / 'restaurant.yaml').resolve()}\n"
                    f"room: {{size: [{x}, {y}], center: table, doors: [{{at: [0.0, {-y / 2}], width: 1.0}}]}}\n",
                    encoding="utf-8")
    return load_spec(path)


def test_a_walk_out_from_beside_a_seat_steps_out_before_it_turns_to_its_way(tmp_path):
    """Keyframes 7-8 of the 10-table, 40-keyframe dinner service (benchmarks/dinner_service.py, solved with seed
    0), table 3 only (tests/data/restaurant-step-out-past-a-seat.json), in that service's 12 m by 9 m room:
    waiter3 stands facing the table with his knees 2 mm off chair3.3's seat, and his way out leaves past the
    seat's corner. The turn on the spot stops within 30 degrees of the way's heading (which looks 0.4 m ahead),
    and the walk's first steps turned the rest while he had moved under 3 cm: facing the way there puts his
    knees into the seat, and they went 1.1 cm in (the checker's walker-collision). The first steps now turn
    only as far as keeps the body as clear as the start, and the rest once he has stepped out."""
    spec, snippet, animation = _passing_fixture("restaurant", "restaurant-step-out-past-a-seat",
                                                _dinner_room(tmp_path, 12.0, 9.0))
    track = animation.tracks["waiter3"]
    rows = np.arange(len(track.labels))
    assert _band_depth(spec, animation, "waiter3", "legs", "chair3.3", "seat", rows).max() <= 0.005
    walking = np.flatnonzero(_walking(animation, "waiter3"))
    turned = np.abs(np.diff(np.unwrap(track.yaw)))
    assert turned.max() <= math.pi / 20 + 1e-9  # the turn rate (pi rad/s at 20 samples a second) still bounds it
    # it does face its way soon after stepping out: within 30 degrees of the way 0.3 m along
    heading = np.arctan2(*np.diff(track.positions[walking[10]:walking[12], :2], axis=0).sum(axis=0)[::-1])
    assert abs(math.remainder(float(track.yaw[walking[11]] - heading), 2 * math.pi)) <= math.radians(30)


def test_a_turn_on_the_spot_toward_a_way_past_a_seat_turns_only_as_far_as_keeps_clear(tmp_path):
    """Keyframes 9-10 of the 4-table, 10-keyframe dinner service (benchmarks/dinner_service.py, seed 0), table 1
    only (tests/data/restaurant-turn-toward-a-way-past-a-seat.json), in that service's 9 m by 6 m room: waiter1
    turns 135 degrees on the spot, the shorter way, toward a way that leaves past chair1.3's seat; facing the way
    there puts his knees into the seat, and the turn swung them 1.8 cm in (1.0 cm with the first steps alone
    mended; the checker's walker-collision). The turn now pauses where going on would go deeper than the start,
    and finishes as he steps out."""
    spec, snippet, animation = _passing_fixture("restaurant", "restaurant-turn-toward-a-way-past-a-seat",
                                                _dinner_room(tmp_path, 9.0, 6.0))
    track = animation.tracks["waiter1"]
    rows = np.arange(len(track.labels))
    assert _band_depth(spec, animation, "waiter1", "legs", "chair1.3", "seat", rows).max() <= 0.005
    assert np.abs(np.diff(np.unwrap(track.yaw))).max() <= math.pi / 20 + 1e-9
    assert tuple(track.positions[-1]) == snippet.poses[1]["waiter1"].position


def test_a_way_through_a_gap_takes_its_widest_line_between_the_grid_cells(tmp_path):
    """Keyframes 5-6 of the 8-table, 10-keyframe dinner service (benchmarks/dinner_service.py, solved with seed
    1; tests/data/restaurant-through-a-gap-between-cells.json), in that service's 12 m by 6 m room: waiter6's way
    to his table passes between chair7.3's back and the next table through a gap a little wider than his body.
    The walking grid's way runs through cell centres 5 cm apart, and the cells it could take all had his torso
    1.6 cm into the back's room; the walk went 1.2 cm into the back (the checker's walker-collision). The
    squeezed stretch is now resampled and moved, within half a cell, into the gap's widest line: clear of it."""
    spec, snippet, animation = _passing_fixture("restaurant", "restaurant-through-a-gap-between-cells",
                                                _dinner_room(tmp_path, 12.0, 6.0))
    rows = np.flatnonzero(_walking(animation, "waiter6"))
    assert len(rows) and _band_depth(spec, animation, "waiter6", "torso", "chair7.3", "back", rows).max() <= 0.005
    track = animation.tracks["waiter6"]
    assert tuple(track.positions[-1]) == snippet.poses[1]["waiter6"].position  # the way still ends where it should
