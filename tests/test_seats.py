"""Furniture with several seats (docs/spec-language.md, "Seat, head and hand anchors"): a sofa for three takes
three sitters, each at a seat of its own, kept from keyframe to keyframe; a chair takes one (the default rule "a
sitter per seat"); the solver puts each sitter at its seat and snippet check finds a sitter between two seats."""

from __future__ import annotations

import math

import pytest

from app.check import check_snippet, format_verdict
from constraints.compiler import check_descriptions, compile_constraints
from constraints.errors import CompileError
from dsl.errors import SpecError
from dsl.spec import parse_spec
from snippet.model import CharacterPose, ObjectPose, Snippet
from snippet.model import KeyframeDescription as G
from solver.pipeline import instantiate

LOUNGE = """format: activity-snippets/spec
version: 1
venue: lounge
room: {size: [5.0, 4.0], center: sofa}
characters:
  footprint: {circle: 0.25}
  bands:
    - {name: legs, from: 0.0, to: 0.6, footprint: {circle: 0.14}, offset: [0.05, 0.0]}
    - {name: torso, from: 0.6, to: 1.45, footprint: {circle: 0.2}}
nodes:
  guest: {kind: character}
  sofa:
    kind: furniture
    roles: [seating]
    footprint: {box: [0.9, 2.0]}
    bands:
      - {name: seat, from: 0.0, to: 0.45}
      - {name: back, from: 0.45, to: 0.9, footprint: {box: [0.2, 2.0]}, offset: [-0.35, 0.0]}
    seats:
      - {height: 0.45, offset: [0.1, 0.65]}
      - {height: 0.45, offset: [0.1, 0.0]}
      - {height: 0.45, offset: [0.1, -0.65]}
  chair:
    kind: furniture
    roles: [seating]
    footprint: {box: [0.5, 0.5]}
    bands: [{name: seat, from: 0.0, to: 0.45}]
    seat: {height: 0.45}
edges:
  sit on:
    reverse: sat on by
    when: u is character and v is seating
    templates:
      - {kind: attachment, parent: v, anchor: seat}
      - {kind: orientation, auxiliary: true, s: "dot(u.forward, v.forward)"}
  sitting: {self: true}
"""

GUESTS = [("ann", "guest"), ("bob", "guest"), ("cy", "guest"), ("dee", "guest")]


@pytest.fixture(scope="module")
def lounge():
    return parse_spec(LOUNGE, "lounge.yaml")


def seated(on: dict[str, str]) -> G:
    return G.build([("sofa", "sofa"), ("chair", "chair"), *GUESTS],
                   [(g, seat, "sit on") for g, seat in on.items()] + [(g, g, "sitting") for g in on])


def test_a_sofa_has_seats_and_the_first_is_its_seat(lounge):
    sofa, chair = lounge.categories["sofa"], lounge.categories["chair"]
    assert [s.offset for s in sofa.seats] == [(0.1, 0.65), (0.1, 0.0), (0.1, -0.65)]
    assert sofa.seat == sofa.seats[0] and chair.seats == (chair.seat,)
    with pytest.raises(SpecError) as info:
        both = LOUNGE.replace("    seat: {height: 0.45}\n", "    seat: {height: 0.45}\n    seats: [{height: 0.4}]\n")
        parse_spec(both, "lounge.yaml")
    assert info.value.message == ("nodes.chair.seats: give 'seat' (one seat) or 'seats' (every seat, the first is "
                                  "v.seat), not both")


def test_sitters_take_the_seats_in_turn_and_keep_them(lounge):
    frames = [seated({"bob": "sofa"}), seated({"ann": "sofa", "bob": "sofa", "cy": "sofa"}),
              seated({"ann": "sofa", "cy": "sofa"})]
    compiled = compile_constraints(lounge, frames)
    seats = {(a.frame, a.child): a.hand for a in compiled.attachments if a.anchor == "seat"}
    # bob came first and keeps the first seat; ann and cy take the free ones in id order, and keep them
    assert seats == {(0, "bob"): 0, (1, "bob"): 0, (1, "ann"): 1, (1, "cy"): 2, (2, "ann"): 1, (2, "cy"): 2}


def test_more_sitters_than_seats_are_refused(lounge):
    check_descriptions(lounge, [seated({"ann": "sofa", "bob": "sofa", "cy": "sofa", "dee": "chair"})])
    with pytest.raises(CompileError) as info:
        check_descriptions(lounge, [seated({"ann": "chair", "bob": "chair"})])
    assert str(info.value) == ("$.keyframes[0]: keyframe 1: 'chair' (chair) is the parent of 2 'sit on' links "
                               "(ann, bob) (at most 1; rule 'a sitter per seat')")
    with pytest.raises(CompileError) as info:
        check_descriptions(lounge, [seated({g: "sofa" for g, _ in GUESTS})])
    assert "is the parent of 4 'sit on' links (ann, bob, cy, dee) (at most 3; rule 'a sitter per seat')" in str(
        info.value)


@pytest.mark.parametrize("seed", [0, 1])
def test_three_on_a_sofa_sit_each_at_a_seat(lounge, seed):
    frames = [seated({"ann": "sofa", "bob": "sofa", "cy": "sofa"})]
    snippet = instantiate(compile_constraints(lounge, frames), seed=seed).snippet
    poses = snippet.poses[0]
    sofa = poses["sofa"]
    c, s = math.cos(sofa.orientation), math.sin(sofa.orientation)
    points = [(sofa.position[0] + c * ox - s * oy, sofa.position[1] + s * ox + c * oy)
              for ox, oy in ((0.1, 0.65), (0.1, 0.0), (0.1, -0.65))]
    taken = [min(range(3), key=lambda n: math.dist(points[n], poses[g].position[:2])) for g in ("ann", "bob", "cy")]
    assert sorted(taken) == [0, 1, 2]
    sitters = ("ann", "bob", "cy")
    assert all(math.dist(points[n], poses[g].position[:2]) < 1e-6 for n, g in zip(taken, sitters, strict=True))
    verdict = check_snippet(snippet, lounge)
    assert verdict.passed, format_verdict(verdict)


def test_the_check_finds_a_sitter_between_two_seats(lounge):
    frame = seated({"ann": "sofa", "bob": "sofa"})
    poses = {"sofa": ObjectPose((0.0, 0.0, 0.0), 0.0), "chair": ObjectPose((1.5, 1.5, 0.0), 0.0),
             "ann": CharacterPose((0.1, 0.65, 0.0), 0.0), "bob": CharacterPose((0.1, -0.65, 0.0), 0.0),
             "cy": CharacterPose((-1.5, 1.5, 0.0), 0.0), "dee": CharacterPose((-1.5, -1.5, 0.0), 0.0)}
    assert check_snippet(Snippet("lounge", "lounge", (frame,), (poses,)), lounge).passed  # the first, the last seat
    poses["bob"] = CharacterPose((0.1, -0.3, 0.0), 0.0)  # between the middle seat and the last
    verdict = check_snippet(Snippet("lounge", "lounge", (frame,), (poses,)), lounge)
    assert [(f.kind, f.instances, round(f.depth, 2)) for f in verdict.failures] == [("off-seat", ("bob", "sofa"), 0.3)]
    assert "the nearest seat of sofa" in verdict.failures[0].detail
