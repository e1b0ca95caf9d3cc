"""The independent plausibility check (app/check.py): hand-broken snippets are caught with the right kind,
instances and size; hand-made correct ones pass."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from app.animation import animate
from app.check import (
    KINDS,
    Failure,
    Verdict,
    check_snippet,
    format_verdict,
    penetration_depth,
    pose_footprint,
)
from dsl.descriptions import DescriptionRule
from dsl.geometry import Footprint
from dsl.spec import load_spec
from snippet.errors import UserError
from snippet.model import CharacterPose, KeyframeDescription, ObjectPose, Snippet
from snippet.resources import shipped_spec

HALF_PI = math.pi / 2


@pytest.fixture(scope="module")
def restaurant():
    return load_spec(shipped_spec("restaurant"))


@pytest.fixture(scope="module")
def kitchen():
    return load_spec(shipped_spec("kitchen"))


def hand(x: float, y: float, body: float) -> tuple[float, float, float]:
    """The restaurant's hand anchor (offset (0.3, -0.15), 1.0 m up) of a character at (x, y) facing ``body``."""
    c, s = math.cos(body), math.sin(body)
    return (x + 0.3 * c + 0.15 * s, y + 0.3 * s - 0.15 * c, 1.0)


def dinner():
    """A correct restaurant keyframe: two seated customers at a table with a plate each, a waiter standing
    at the table's long side holding a third plate. Returns (nodes, edges, poses) to break."""
    nodes = [("table", "table"), ("chair-1", "chair"), ("customer-1", "customer"), ("chair-2", "chair"),
             ("customer-2", "customer"), ("plate-1", "plate"), ("plate-2", "plate"), ("waiter", "waiter"),
             ("plate-3", "plate")]
    edges = [("customer-1", "chair-1", "sit on"), ("customer-1", "customer-1", "sitting"),
             ("customer-2", "chair-2", "sit on"), ("customer-2", "customer-2", "sitting"),
             ("plate-1", "table", "above"), ("plate-2", "table", "above"), ("waiter", "waiter", "standing"),
             ("waiter", "plate-3", "hold"), ("waiter", "table", "on the side of")]
    poses = {"table": ObjectPose((0.0, 0.0, 0.0), 0.0),
             "chair-1": ObjectPose((0.72, 0.0, 0.0), math.pi), "customer-1": CharacterPose((0.72, 0.0, 0.0), math.pi),
             "chair-2": ObjectPose((-0.72, 0.0, 0.0), 0.0), "customer-2": CharacterPose((-0.72, 0.0, 0.0), 0.0, 0.2),
             "plate-1": ObjectPose((0.25, 0.0, 0.75), 0.0), "plate-2": ObjectPose((-0.25, 0.0, 0.75), 0.0),
             "waiter": CharacterPose((0.0, 1.0, 0.0), -HALF_PI), "plate-3": ObjectPose(hand(0.0, 1.0, -HALF_PI), 0.0)}
    return nodes, edges, poses


def one(nodes, edges, poses, venue="restaurant") -> Snippet:
    return Snippet("test", venue, (KeyframeDescription.build(nodes, edges),), (poses,))


def only(verdict: Verdict, kind: str) -> Failure:
    """The verdict's one failure, which must be of ``kind``."""
    assert [f.kind for f in verdict.failures] == [kind], format_verdict(verdict)
    return verdict.failures[0]


# -- clean snippets pass ---------------------------------------------------------------------------------------


def test_a_correct_restaurant_keyframe_passes(restaurant):
    verdict = check_snippet(one(*dinner()), restaurant)
    assert verdict.passed, format_verdict(verdict)
    assert verdict.counts == dict.fromkeys(KINDS, 0)
    assert format_verdict(verdict) == "plausibility: passed (1 keyframe, tolerance 1 cm)"


def test_a_correct_walk_carrying_a_plate_passes(restaurant):
    nodes, edges, poses = dinner()
    end = math.atan2(0.8, -1.5)
    later = dict(poses, waiter=CharacterPose((-1.5, 1.8, 0.0), end))
    later["plate-3"] = ObjectPose(hand(-1.5, 1.8, end), 0.0)
    frames = (KeyframeDescription.build(nodes, edges), KeyframeDescription.build(nodes, edges))
    snippet = Snippet("test", "restaurant", frames, (poses, later))
    verdict = check_snippet(snippet, restaurant)
    assert verdict.passed, format_verdict(verdict)
    assert verdict.samples > 20  # the walk's samples were checked


def test_a_correct_kitchen_keyframe_passes(kitchen):
    nodes = [("counter", "counter"), ("dish", "dish"), ("soup", "soup"), ("pot", "pot"), ("onion", "onion"),
             ("chef", "chef")]
    edges = [("dish", "counter", "above"), ("soup", "dish", "inside"), ("onion", "pot", "inside"),
             ("chef", "chef", "standing")]
    poses = {"counter": ObjectPose((0.0, 0.0, 0.0), 0.0), "dish": ObjectPose((0.1, 0.1, 0.9), 0.3),
             "soup": ObjectPose((0.12, 0.1, 0.93), 0.0), "pot": ObjectPose((0.6, 0.0, 0.0), 0.0),
             "onion": ObjectPose((0.65, 0.05, 0.95), 0.0), "chef": CharacterPose((0.6, 0.6, 0.0), -HALF_PI)}
    verdict = check_snippet(one(nodes, edges, poses, "kitchen"), kitchen)
    assert verdict.passed, format_verdict(verdict)


# -- broken snippets are caught ----------------------------------------------------------------------------------


def test_two_plates_overlapping_on_one_table_collide(restaurant):
    nodes, edges, poses = dinner()
    poses["plate-2"] = ObjectPose((0.09, 0.0, 0.75), 0.0)  # 16 cm from plate-1: 13 + 13 - 16 = 10 cm deep
    failure = only(check_snippet(one(nodes, edges, poses), restaurant), "collision")
    assert set(failure.instances) == {"plate-1", "plate-2"}
    assert failure.depth == pytest.approx(0.10, abs=1e-9)
    assert failure.keyframe == 1


def test_two_people_at_one_table_are_not_exempt(restaurant):
    nodes, edges, poses = dinner()
    nodes = nodes + [("customer-3", "customer")]
    poses["customer-3"] = CharacterPose((0.72, 0.3, 0.0), math.pi)  # standing beside customer-1, torsos 30 cm apart
    failures = check_snippet(one(nodes, edges, poses), restaurant).failures
    torso = [f for f in failures if set(f.instances) == {"customer-1", "customer-3"}]
    assert len(torso) == 1 and torso[0].kind == "collision"
    assert torso[0].depth == pytest.approx(0.4 - 0.3, abs=1e-9)


def test_a_sitter_lifted_off_the_seat(restaurant):
    nodes, edges, poses = dinner()
    poses["customer-1"] = CharacterPose((0.72, 0.0, 0.2), math.pi)
    failure = only(check_snippet(one(nodes, edges, poses), restaurant), "off-seat")
    assert failure.instances == ("customer-1", "chair-1")
    assert failure.depth == pytest.approx(0.2, abs=1e-9)


def test_an_item_hanging_half_off_the_table_edge(restaurant):
    nodes, edges, poses = dinner()
    nodes = nodes + [("menu", "menu")]
    edges = edges + [("menu", "table", "above")]
    poses["menu"] = ObjectPose((0.39, 0.35, 0.75), 0.0)  # 0.3 m long, its centre 1 cm inside the 0.4 m edge
    failure = only(check_snippet(one(nodes, edges, poses), restaurant), "overhang")
    assert failure.instances == ("menu", "table")
    assert failure.depth == pytest.approx(0.39 + 0.15 - 0.4, abs=1e-9)
    # its centre off the top: it would fall
    poses["menu"] = ObjectPose((0.45, 0.35, 0.75), HALF_PI)
    failure = only(check_snippet(one(nodes, edges, poses), restaurant), "unsupported")
    assert failure.depth == pytest.approx(0.45 + 0.11 - 0.4, abs=1e-9) and "would fall" in failure.detail


def test_an_item_at_its_parent_s_base_height_instead_of_its_top(kitchen):
    nodes = [("counter", "counter"), ("dish", "dish"), ("soup", "soup")]
    edges = [("dish", "counter", "above"), ("soup", "dish", "inside")]
    poses = {"counter": ObjectPose((0.0, 0.0, 0.0), 0.0), "dish": ObjectPose((0.1, 0.1, 0.9), 0.0),
             "soup": ObjectPose((0.1, 0.1, 0.9), 0.0)}  # at the dish's base; its top is 3 cm higher
    failure = only(check_snippet(one(nodes, edges, poses, "kitchen"), kitchen), "unsupported")
    assert failure.instances == ("soup", "dish")
    assert failure.depth == pytest.approx(0.03, abs=1e-9)
    # and a dish on the counter at the counter's base height
    poses = dict(poses, dish=ObjectPose((0.1, 0.1, 0.0), 0.0), soup=ObjectPose((0.1, 0.1, 0.03), 0.0))
    failures = check_snippet(one(nodes, edges, poses, "kitchen"), kitchen).failures
    assert [(f.kind, f.instances) for f in failures] == [("collision", ("counter", "soup")),
                                                         ("unsupported", ("dish", "counter"))]
    assert failures[1].depth == pytest.approx(0.9, abs=1e-9)
    assert failures[0].depth == pytest.approx(0.3 - 0.1 + 0.11, abs=1e-9)  # the soup sits inside the counter


def test_an_ingredient_sticking_out_of_the_pot(kitchen):
    nodes = [("pot", "pot"), ("onion", "onion")]
    poses = {"pot": ObjectPose((0.0, 0.0, 0.0), 0.0), "onion": ObjectPose((0.14, 0.0, 0.95), 0.0)}
    failure = only(check_snippet(one(nodes, [("onion", "pot", "inside")], poses, "kitchen"), kitchen), "overhang")
    assert failure.instances == ("onion", "pot")
    assert failure.depth == pytest.approx(0.14 + 0.05 - 0.16, abs=1e-6)  # the pot's inside is 0.16 m in radius


def test_walkers_whose_paths_cross_at_the_same_time(restaurant):
    nodes = [("waiter-a", "waiter"), ("waiter-b", "waiter")]
    edges = [("waiter-a", "waiter-a", "walking"), ("waiter-b", "waiter-b", "walking")]
    start = {"waiter-a": CharacterPose((-1.5, 0.0, 0.0), 0.0), "waiter-b": CharacterPose((0.0, -1.5, 0.0), HALF_PI)}
    crossing = {"waiter-a": CharacterPose((1.5, 0.0, 0.0), 0.0), "waiter-b": CharacterPose((0.0, 1.5, 0.0), HALF_PI)}
    frame = KeyframeDescription.build(nodes, edges)
    snippet = Snippet("test", "restaurant", (frame, frame), (start, crossing))
    animation = animate(snippet, restaurant)
    assert check_snippet(snippet, restaurant, animation).passed  # the animation has them keep clear
    # waiter-b walking as waiter-a does, turned by a quarter: the two meet in the middle
    a, b = animation.tracks["waiter-a"], animation.tracks["waiter-b"]
    met = replace(b, positions=a.positions[:, [1, 0, 2]], yaw=HALF_PI - a.yaw, labels=a.labels)
    animation = replace(animation, tracks=dict(animation.tracks, **{"waiter-b": met}))
    verdict = check_snippet(snippet, restaurant, animation)
    failure = only(verdict, "walker-clearance")
    assert failure.instances == ("waiter-a", "waiter-b") and failure.keyframe is None
    assert animation.keyframe_times[0] + 1.0 <= failure.time < animation.keyframe_times[1]
    state = animation.at(failure.time)
    apart = math.dist(state["waiter-a"].position[:2], state["waiter-b"].position[:2])
    assert failure.depth == pytest.approx(0.2 + 0.2 - apart, abs=1e-9)
    assert failure.depth > 0.3  # they meet in the middle
    # the same walk a metre apart passes
    parallel = {"waiter-a": CharacterPose((-1.5, 1.0, 0.0), 0.0), "waiter-b": CharacterPose((-1.5, 0.0, 0.0), 0.0)}
    ahead = {"waiter-a": CharacterPose((1.5, 1.0, 0.0), 0.0), "waiter-b": CharacterPose((1.5, 0.0, 0.0), 0.0)}
    clean = check_snippet(Snippet("test", "restaurant", (frame, frame), (parallel, ahead)), restaurant)
    assert clean.passed, format_verdict(clean)


def walk_past_the_table(restaurant):
    """A waiter walking 3 m along a line through a table's centre: the snippet, its animation, the waiter's
    track and the track's positions pulled onto that straight line (through the table)."""
    nodes = [("table", "table"), ("waiter", "waiter")]
    frame = KeyframeDescription.build(nodes, [("waiter", "waiter", "walking")])
    start = {"table": ObjectPose((0.0, 0.0, 0.0), 0.0), "waiter": CharacterPose((-1.5, 0.0, 0.0), 0.0)}
    end = dict(start, waiter=CharacterPose((1.5, 0.0, 0.0), 0.0))
    snippet = Snippet("test", "restaurant", (frame, frame), (start, end))
    animation = animate(snippet, restaurant)
    track = animation.tracks["waiter"]
    straight = track.positions.copy()
    straight[:, 1] = 0.0
    return snippet, animation, track, straight


def test_a_walker_through_the_table(restaurant):
    snippet, animation, track, straight = walk_past_the_table(restaurant)
    assert check_snippet(snippet, restaurant, animation).passed  # the animation walks around the table
    # the same samples pulled onto the straight line through the table
    through = replace(animation, tracks=dict(animation.tracks, waiter=replace(track, positions=straight)))
    failure = only(check_snippet(snippet, restaurant, through), "walker-collision")
    assert failure.instances == ("waiter", "table") and "torso of waiter into top of table" in failure.detail
    x = straight[int(round(failure.time * through.fps)), 0]
    assert failure.depth == pytest.approx(0.2 + 0.4 - abs(x), abs=1e-9)  # its radius plus its centre's depth
    assert failure.depth > 0.5


def test_a_body_that_moves_is_judged_whatever_its_label(restaurant):
    """A turn about the knees at a walk's end is labelled ``standing`` but moves the body: the user sees it go
    through the table all the same, so the check judges every sample at which a character moved."""
    snippet, animation, track, straight = walk_past_the_table(restaurant)
    standing = replace(track, positions=straight, labels=("standing",) * len(track.labels))
    failure = only(check_snippet(snippet, restaurant, replace(animation, tracks=dict(animation.tracks,
                                                                                     waiter=standing))),
                   "walker-collision")
    assert failure.instances == ("waiter", "table") and failure.depth > 0.5
    # held still in the middle of the table the whole transition, it moves at no sample: the keyframes judge it
    still = np.repeat(straight[len(straight) // 2][None], len(straight), axis=0)
    held = replace(track, positions=still, yaw=np.zeros(len(straight)), labels=("standing",) * len(track.labels))
    verdict = check_snippet(snippet, restaurant, replace(animation, tracks=dict(animation.tracks, waiter=held)))
    assert not [f for f in verdict.failures if f.kind in ("walker-collision", "walker-clearance")]


def test_a_sitting_customer_without_a_seat(restaurant):
    nodes, edges, poses = dinner()
    edges = [e for e in edges if e[:2] != ("customer-2", "chair-2")]
    poses["customer-2"] = CharacterPose((-1.5, -1.5, 0.0), 0.0)  # sitting in the open
    failure = only(check_snippet(one(nodes, edges, poses), restaurant), "description")
    assert failure.instances == ("customer-2",) and failure.depth is None
    assert "sitting needs a seat" in failure.detail and "'sit on'" in failure.detail


def test_a_held_item_away_from_the_hand(restaurant):
    nodes, edges, poses = dinner()
    x, y, z = hand(0.0, 1.0, -HALF_PI)
    poses["plate-3"] = ObjectPose((x - 0.4, y, z), 0.0)
    failure = only(check_snippet(one(nodes, edges, poses), restaurant), "off-hand")
    assert failure.instances == ("plate-3", "waiter")
    assert failure.depth == pytest.approx(0.4, abs=1e-9)


def test_a_chair_partly_outside_the_room(restaurant):
    nodes, edges, poses = dinner()
    nodes = nodes + [("chair-3", "chair")]
    poses["chair-3"] = ObjectPose((3.9, 0.0, 0.0), 0.0)  # 0.45 m wide, the wall at x = 4
    failure = only(check_snippet(one(nodes, edges, poses), restaurant), "out-of-room")
    assert failure.instances == ("chair-3",)
    assert failure.depth == pytest.approx(3.9 + 0.225 - 4.0, abs=1e-9)


def test_loose_items_rest_on_a_top_not_on_the_floor(restaurant):
    nodes, edges, poses = dinner()
    nodes = nodes + [("glass", "wine glass")]
    poses["glass"] = ObjectPose((0.0, 0.3, 0.75), 0.0)  # on the table, no edge: fine
    assert check_snippet(one(nodes, edges, poses), restaurant).passed
    poses["glass"] = ObjectPose((2.0, 2.0, 0.0), 0.0)  # on the floor, though a loose item rests on a table here
    failure = only(check_snippet(one(nodes, edges, poses), restaurant), "unsupported")
    assert failure.instances == ("glass",) and failure.depth == pytest.approx(0.75)
    poses["glass"] = ObjectPose((2.0, 2.0, 0.5), 0.0)  # in mid-air
    assert only(check_snippet(one(nodes, edges, poses), restaurant), "unsupported").instances == ("glass",)


def test_the_description_rules(restaurant):
    nodes, edges, poses = dinner()
    # plate-3 held and on the table at once
    failures = check_snippet(one(nodes, edges + [("plate-3", "table", "above")], poses), restaurant).failures
    rule = [f for f in failures if f.kind == "description"]
    assert len(rule) == 1 and rule[0].instances == ("plate-3", "table", "waiter")
    assert rule[0].detail.startswith("held, or on or in one thing")
    # three items in hand
    nodes = nodes + [("glass", "wine glass"), ("bottle", "bottle")]
    edges = edges + [("waiter", "glass", "hold"), ("waiter", "bottle", "hold")]
    poses = dict(poses, glass=poses["plate-3"], bottle=poses["plate-3"])
    failures = check_snippet(one(nodes, edges, poses), restaurant).failures
    rule = [f for f in failures if f.kind == "description"]
    assert [f.instances for f in rule] == [("waiter", "bottle", "glass", "plate-3")]
    assert "at most two items in hand" in rule[0].detail
    # held items share the one hand point: they collide with one another (siblings are not exempt)
    assert {f.instances for f in failures if f.kind == "collision"} >= {("glass", "plate-3")}


def test_a_spec_rule_is_checked(restaurant):
    # the spec's own description rules are the checker's: a rule added to the spec is checked
    nodes, edges, poses = dinner()
    edges = edges + [("waiter", "waiter", "eating")]
    assert check_snippet(one(nodes, edges, poses), restaurant).passed
    strict = replace(restaurant, description_rules=restaurant.description_rules + (
        DescriptionRule("eating needs a seat", frozenset({"seat"}), "child", when="eating", least=1),))
    failure = only(check_snippet(one(nodes, edges, poses), strict), "description")
    assert failure.instances == ("waiter",) and failure.detail.startswith("eating needs a seat: is eating but")


# -- the measure itself --------------------------------------------------------------------------------------------


def test_penetration_depth_is_the_minimum_translation_distance():
    square = Footprint("box", size=(1.0, 1.0))
    a = pose_footprint(square, 0.0, 0.0, 0.0)
    # a diamond whose left corner pokes 10 cm into the square's right edge
    diamond = pose_footprint(square, 0.5 + math.sqrt(0.5) - 0.1, 0.0, math.pi / 4)
    assert penetration_depth(a, diamond) == pytest.approx(0.1, abs=1e-9)
    assert penetration_depth(a, pose_footprint(square, 1.5, 0.0, 0.3)) == 0.0
    # a circle whose centre is inside the box: its radius plus the centre's depth
    circle = pose_footprint(Footprint("circle", radius=0.2), 0.45, 0.0, 0.0)
    assert penetration_depth(a, circle) == pytest.approx(0.05 + 0.2, abs=1e-9)
    # a non-convex L: a lower bound from its convex pieces, never a false overlap in its notch
    ell = Footprint("polygon", vertices=((0, 0), (1, 0), (1, 0.2), (0.2, 0.2), (0.2, 1), (0, 1)))
    notch = pose_footprint(Footprint("circle", radius=0.1), 0.6, 0.6, 0.0)
    assert penetration_depth(pose_footprint(ell, 0.0, 0.0, 0.0), notch) == 0.0
    poking = pose_footprint(Footprint("circle", radius=0.1), 0.6, 0.25, 0.0)
    assert penetration_depth(pose_footprint(ell, 0.0, 0.0, 0.0), poking) == pytest.approx(0.05, abs=1e-9)


# -- the verdict ----------------------------------------------------------------------------------------------------


def test_the_verdict_is_deterministic_and_serialisable(restaurant):
    nodes, edges, poses = dinner()
    poses["plate-2"] = ObjectPose((0.09, 0.0, 0.75), 0.0)
    poses["customer-1"] = CharacterPose((0.72, 0.0, 0.2), math.pi)
    nodes = nodes + [("chair-3", "chair")]
    poses["chair-3"] = ObjectPose((3.9, 0.0, 0.0), 0.0)
    first = check_snippet(one(nodes, edges, poses), restaurant)
    again = check_snippet(one(list(reversed(nodes)), list(reversed(edges)), poses), restaurant)
    data = first.to_dict()
    assert json.loads(json.dumps(data)) == data
    assert data["passed"] is False and data["counts"]["collision"] == 1 and data["counts"]["off-seat"] == 1
    assert sorted(map(json.dumps, data["failures"])) == sorted(json.dumps(f) for f in again.to_dict()["failures"])
    assert first.worst(1)[0].kind == "off-seat"  # 20 cm, the largest
    text = format_verdict(first, limit=2)
    lines = text.splitlines()
    assert lines[0] == "plausibility: 3 failures in 1 keyframe (out-of-room 1, collision 1, off-seat 1)"
    assert lines[1].startswith("  keyframe 1  off-seat 20.0 cm  customer-1 / chair-1")
    assert lines[2].startswith("  keyframe 1  out-of-room 12.5 cm  chair-3")
    assert lines[3] == "  … and 1 more"


def test_a_snippet_without_poses_or_of_another_venue_is_refused(restaurant):
    frame = KeyframeDescription.build([("table", "table")])
    with pytest.raises(UserError, match="no poses"):
        check_snippet(Snippet("test", "restaurant", (frame,)), restaurant)
    with pytest.raises(UserError, match="venue"):
        check_snippet(Snippet("test", "kitchen", (frame,), ({"table": ObjectPose((0, 0, 0), 0)},)), restaurant)


def test_a_held_item_may_be_in_either_hand(restaurant):
    waiter = restaurant.categories["waiter"]
    assert len(waiter.hands) == 2
    frame = KeyframeDescription.build([("w", "waiter"), ("p", "plate")], [("w", "p", "hold"), ("w", "w", "standing")])
    body = CharacterPose((0.0, 0.0, 0.0), 0.0)
    for hand in waiter.hands:  # at the body's yaw 0 a hand's world point is its offset, at its height
        at = ObjectPose((hand.offset[0], hand.offset[1], hand.height), 0.0)
        snippet = Snippet("serve food", "restaurant", (frame,), ({"w": body, "p": at},))
        assert check_snippet(snippet, restaurant, walks=False).counts["off-hand"] == 0
    between = ObjectPose((waiter.hands[0].offset[0], 0.6, waiter.hands[0].height), 0.0)
    snippet = Snippet("serve food", "restaurant", (frame,), ({"w": body, "p": between},))
    failure = only(check_snippet(snippet, restaurant, walks=False), "off-hand")
    nearest = min(abs(0.6 - h.offset[1]) for h in waiter.hands)
    assert failure.depth == pytest.approx(nearest, abs=1e-9)


def test_what_the_spec_lets_share_a_place_is_no_collision():
    kitchen = load_spec(shipped_spec("kitchen"))
    assert kitchen.categories["mixer"].shares and not kitchen.categories["pot"].shares
    for appliance, shared in (("mixer", True), ("pot", False)):
        frame = KeyframeDescription.build([("m", appliance), ("a", "flour"), ("b", "chocolate")],
                                          [("a", "m", "inside"), ("b", "m", "inside")])
        top = kitchen.categories[appliance].tops["inside"].height
        poses = {"m": ObjectPose((0.0, 0.0, 0.0), 0.0), "a": ObjectPose((-0.03, 0.0, top), 0.0),
                 "b": ObjectPose((0.03, 0.0, top), 0.0)}
        verdict = check_snippet(Snippet("prepare cake", "kitchen", (frame,), (poses,)), kitchen, walks=False)
        assert (verdict.counts["collision"] == 0) == shared, format_verdict(verdict)


def test_menus_piled_in_one_hand_do_not_collide_plates_do(restaurant):
    waiter = restaurant.categories["waiter"]
    hand = waiter.hands[0]
    at = ObjectPose((hand.offset[0], hand.offset[1], hand.height), 0.0)
    for item, stacks in (("menu", True), ("plate", False)):
        frame = KeyframeDescription.build([("w", "waiter"), ("x", item), ("y", item)],
                                          [("w", "x", "hold"), ("w", "y", "hold"), ("w", "w", "standing")])
        poses = {"w": CharacterPose((0.0, 0.0, 0.0), 0.0), "x": at, "y": at}
        verdict = check_snippet(Snippet("take orders", "restaurant", (frame,), (poses,)), restaurant, walks=False)
        assert (verdict.counts["collision"] == 0) == stacks, format_verdict(verdict)
