"""Lying down (docs/spec-language.md, "Lying down"): a furniture's ``lie`` and a character's ``lying`` body, the
``lie`` attachment and its compile-time checks, the default description rules; the solver lays the character
along the bed at the mattress with its lying body as its collider; the independent check (app/check.py) judges
it; the animation gets it out of bed and into it; the pictures, the glTF and the 3D page show it lying. The
example venue is examples/venues/hospital-bay.yaml, the hand-written keyframes tests/data/hospital-bay-rounds.json
(tests/data/make_hospital_bay_rounds.py)."""

from __future__ import annotations

import json
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from app.animation import animate
from app.check import check_snippet, format_verdict, pose_footprint
from app.cli import main
from app.export import gltf, skeleton, viewer
from app.export.render import scene_marks
from app.export.skeleton import rig_for
from constraints.compiler import check_descriptions, compile_constraints
from constraints.errors import CompileError
from constraints.testing import costs, place
from dsl.errors import SpecError
from dsl.geometry import Footprint
from dsl.spec import load_spec, parse_spec
from snippet.io import read_snippet
from snippet.model import CharacterPose, KeyframeDescription, ObjectPose, Snippet
from solver.pipeline import instantiate
from solver.problem import Problem
from tests.gltf_tools import Glb, assert_valid

ROOT = Path(__file__).resolve().parent.parent
BAY = ROOT / "examples" / "venues" / "hospital-bay.yaml"
ROUNDS = ROOT / "tests" / "data" / "hospital-bay-rounds.json"
BAY_TEXT = BAY.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def bay():
    return load_spec(BAY)


@pytest.fixture(scope="module")
def rounds(bay):
    """The rounds, instantiated (seed 0: every constraint met, the check passes; seed 1 was, before the solver's
    group move changed every run's random stream: now the bed's "facing the room" is just over its tolerance there,
    cost 0.0049; seeds 0-5 meet 412 of 414 constraints now, 404 before)."""
    keyframes = read_snippet(ROUNDS)
    result = instantiate(compile_constraints(bay, keyframes.keyframes), seed=0, label=keyframes.label,
                         source=keyframes.source)
    return result


@pytest.fixture(scope="module")
def motion(bay, rounds):
    return animate(rounds.snippet, bay)


def broken(old: str, new: str) -> str:
    """The error the hospital bay's spec gets with one piece of its text replaced."""
    assert old in BAY_TEXT, old
    with pytest.raises(SpecError) as info:
        parse_spec(BAY_TEXT.replace(old, new), "hospital-bay.yaml")
    return str(info.value)


def line_of(text: str, needle: str) -> int:
    return text[:text.index(needle)].count("\n") + 1


# -- the spec language -----------------------------------------------------------------------------------------


def test_a_bed_says_where_the_body_lies_and_where_the_head_goes(bay):
    lie = bay.categories["bed"].lie
    assert (lie.height, lie.offset, lie.head) == (0.55, (0.06, 0.0), (-1.0, 0.0))  # head: back, the -x side
    assert lie.turn == 0.0  # the lying body faces its foot end: +x
    mat = parse_spec("format: activity-snippets/spec\nversion: 1\nvenue: v\nnodes:\n  mat: {kind: furniture, "
                     "footprint: {box: [2, 2]}, lie: {height: 0.1, head: [0, 2]}}\nedges: {e: {reverse: f}}\n",
                     "v.yaml")
    sideways = mat.categories["mat"].lie
    assert sideways.head == (0.0, 1.0) and sideways.turn == pytest.approx(-math.pi / 2) and sideways.offset == (0, 0)


def test_a_lying_body_is_declared_or_taken_from_the_standing_one(bay):
    assert (bay.categories["patient"].lying.length, bay.categories["patient"].lying.width) == (1.75, 0.5)
    plain = parse_spec(BAY_TEXT.replace("  lying: {length: 1.75, width: 0.5, depth: 0.25}", ""), "b.yaml")
    body = plain.categories["patient"].lying
    # as tall as the top of its head (1.6 + 0.1), as wide as its widest band (the torso's 0.2 m radius), 0.25 deep
    assert (body.length, body.width, body.depth) == (pytest.approx(1.7), pytest.approx(0.4), 0.25)
    assert bay.categories["bed"].lying is None and bay.categories["bed"].lying_posture is bay.categories["bed"]


def test_the_lying_posture_is_the_body_tipped_back_about_its_centre(bay):
    patient = bay.categories["patient"]
    lying = patient.lying_posture
    assert lying.name == "patient" and lying.labels == patient.labels
    assert lying.footprint.size == (1.75, 0.5)
    assert [(b.name, b.low, b.high) for b in lying.bands] == [("body", 0.0, 0.25)]
    # the head, 1.6 m up and 5 cm ahead standing, lies 0.725 m towards the head end and 0.175 m up
    assert (lying.head.offset, lying.head.height) == ((pytest.approx(-0.725), 0.0), pytest.approx(0.175))
    assert lying.hands[0].offset == (pytest.approx(-0.125), -0.15) and lying.hands[1].offset[1] == 0.15


@pytest.mark.parametrize("old, new, message, at", [
    ("when: u is character and v is bed\n    templates:\n      - {kind: attachment, parent: v, anchor: lie}",
     "when: u is character and v is furniture\n    templates:\n      - {kind: attachment, parent: v, anchor: lie}",
     "edges.lie on.templates[0].anchor: 'lie on' may connect 'nurse' -> 'bedside cabinet', but the parent "
     "'bedside cabinet' has no lie; narrow the edge's or the template's 'when', or give 'bedside cabinet' a lie",
     "anchor: lie}"),
    ("when: u is character and v is bed\n    templates:\n      - {kind: attachment, parent: v, anchor: lie}",
     "when: v is bed\n    templates:\n      - {kind: attachment, parent: v, anchor: lie}",
     "'lie on' may connect 'bed' -> 'bed', but the child 'bed' is not a character (furniture): only characters "
     "lie down", "anchor: lie}"),
    ("footprint: {box: [2.1, 1.0]}", "footprint: {box: [1.6, 1.0]}",
     "'lie on' may lay 'nurse' on 'bed', which is too small for its lying body (1.75 m from head to foot, 0.5 m "
     "wide: 0.875 m and 0.25 m each way from its centre); from the place to lie the footprint reaches 0.86 m "
     "towards the head, 0.74 m towards the feet", "anchor: lie}"),
    ("offset: [0.06, 0.0], head: back", "offset: [-0.13, 0.0], head: back",
     "'lie on' may lay 'nurse' on 'bed' with its lying body (0.55 to 0.8 m up) inside the band 'headboard' of "
     "'bed' (0.55 to 1 m): move the 'lie' point clear of it", "anchor: lie}"),
    ("head: back}", "head: bakc}", "nodes.bed.lie.head: no side 'bakc' to put the head at; did you mean 'back'?",
     "bakc}"),
    ("head: back}", "head: [0, 0]}", "nodes.bed.lie.head: the way the head lies has no direction", "[0, 0]}"),
    ("offset: [0.06, 0.0], head: back", "offset: [1.2, 0.0], head: back",
     "nodes.bed.lie.offset: the place to lie [1.2, 0.0] is outside the footprint", "[1.2, 0.0]"),
    ("  cup: {kind: item,", "  cup: {kind: item, lying: {length: 1},",
     "nodes.cup.lying: only characters lie down", "{length: 1}"),
    ("  nurse: {kind: character, roles: [staff]}", "  nurse: {kind: character, roles: [staff], lie: {height: 1, "
     "head: [1, 0]}}", "nodes.nurse.lie: only furniture has a place to lie", "{height: 1, head"),
    ("lie: {height: 0.55, offset: [0.06, 0.0], head: back}", "lie: {height: 0.55, offset: [0.06, 0.0]}",
     "nodes.bed.lie: missing key 'head'", "lie: {height"),
])
def test_a_broken_place_to_lie_is_one_message_at_its_place(old, new, message, at):
    text = BAY_TEXT.replace(old, new)
    error = broken(old, new)
    assert message in error
    first = error.splitlines()[0]
    assert first.startswith(f"hospital-bay.yaml:{line_of(text, at)}:")
    column = int(first.split(":")[2])
    caret = error.splitlines()[-1]
    assert caret.index("^") == column - 1 + 4 and len(caret.strip()) == 1  # the caret under the place


def test_the_cli_says_it_once_with_exit_2(tmp_path, capsys):
    path = tmp_path / "ward.yaml"
    path.write_text(BAY_TEXT.replace("footprint: {box: [2.1, 1.0]}", "footprint: {box: [1.6, 1.0]}"))
    assert main(["compile", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}:") and "too small for its lying body" in err and "Traceback" not in err


def test_the_lying_defaults_come_only_with_a_place_to_lie(bay):
    names = [rule.name for rule in bay.description_rules]
    assert {"lying needs a bed", "standing is not lying", "one bed at a time", "lying is not seated"} <= set(names)
    assert not any("lying" in rule.name or "bed" in rule.name
                   for rule in load_spec(ROOT / "specs" / "restaurant.yaml").description_rules)
    frame = KeyframeDescription.build([("ann", "patient"), ("bed", "bed")], [("ann", "ann", "lying")])
    with pytest.raises(CompileError, match=r"keyframe 1: 'ann' \(patient\) is lying but the child of no 'lie on' "
                                           r"link \(at least 1; rule 'lying needs a bed'\)"):
        check_descriptions(bay, [frame])


def test_one_cannot_sit_on_and_lie_on_one_couch_at_once():
    couch = BAY_TEXT.replace("    lie: {height: 0.55", "    seat: {height: 0.55}\n    lie: {height: 0.55")
    couch = couch.replace("when: u is character and v is seating",
                          "when: u is character and (v is seating or v is bed)")
    spec = parse_spec(couch, "couch.yaml")
    frame = KeyframeDescription.build([("ann", "patient"), ("bed", "bed")],
                                      [("ann", "bed", "lie on"), ("ann", "bed", "sit on")])
    with pytest.raises(CompileError, match="'ann' both lies on and is attached to 'bed'"):
        compile_constraints(spec, [frame])


# -- the constraints: a lying character's head, hands and outline are where it lies ------------------------------


def test_constraints_read_the_lying_head(bay):
    bed = place("bed", 0.0, 0.0)  # the head end at -x: the lying head at x = 0.06 - 0.725
    patient = place("patient", lying_on=bed)
    # the nurse at the foot end looks straight down the bed at the head: nothing to turn
    at_the_foot = costs(bay, "talk to", place("nurse", 1.3, 0.0, facing=math.pi), patient)
    assert at_the_foot == {"within earshot": 0.0, "head to them": 0.0}
    # beside the head, looking across at the head (0.05 m of head offset ahead of the nurse's body)
    beside = costs(bay, "talk to", place("nurse", -0.665, 0.8, facing=-math.pi / 2), patient)
    assert beside["head to them"] < 1e-12
    # the standing head would be 1.6 m up at the bed's middle: beside the head, 0.725 m off to the side of it
    standing = costs(bay, "talk to", place("nurse", -0.665, 0.8, facing=-math.pi / 2),
                     place("patient", 0.06, 0.0, z=0.55))
    assert standing["head to them"] > 0.1


def test_a_lying_character_turns_its_head_on_the_pillow(bay):
    bed = place("bed", 0.0, 0.0)
    nurse = place("nurse", -0.6, 0.8)  # to the lying patient's left (it faces +x), by its head
    looks = [costs(bay, "look at", place("patient", lying_on=bed, head=h), nurse)["orientation"]
             for h in (math.pi / 2, 0.0, -math.pi / 2)]
    assert looks[0] < 0.02 < 0.3 < looks[1] < 0.5 < looks[2]


def test_a_lying_placement_takes_no_pose_of_its_own():
    with pytest.raises(ValueError, match="lies where the bed lays it"):
        place("patient", 1.0, 0.0, lying_on=place("bed"))


# -- the solver ------------------------------------------------------------------------------------------------


def test_the_solver_lays_the_patient_along_the_bed_at_the_mattress(bay, rounds):
    snippet = rounds.snippet
    assert rounds.satisfied == rounds.total
    lie = bay.categories["bed"].lie
    for k in (0, 1, 2, 4):  # in bed
        bed, patient = snippet.poses[k]["bed"], snippet.poses[k]["patient"]
        c, s = math.cos(bed.orientation), math.sin(bed.orientation)
        want = (bed.position[0] + c * lie.offset[0] - s * lie.offset[1],
                bed.position[1] + s * lie.offset[0] + c * lie.offset[1], lie.height)
        assert patient.position == pytest.approx(want, abs=1e-9)
        assert math.remainder(patient.body - bed.orientation - lie.turn, 2 * math.pi) == pytest.approx(0, abs=1e-9)
    assert snippet.poses[3]["patient"].position[2] == 0.0  # standing by the bed in keyframe 4


def test_the_lying_patient_has_no_turn_of_its_own_and_its_lying_body_collides(bay, rounds):
    compiled = compile_constraints(bay, rounds.snippet.keyframes)
    problem = Problem(compiled)
    i = problem.index["patient"]
    lying = problem.variables[problem.var_of[0, i]]
    assert lying.kind == "attached" and "yaw" not in lying.params
    assert "yaw" in problem.variables[problem.var_of[3, i]].params  # standing: its own
    heights = set()
    for part in problem.band_pairs.parts:
        for n, (k, a, b) in enumerate(zip(part.frames, part.a, part.b, strict=True)):
            if k == 0 and i in (a, b):
                heights.add((float(part.lo_a[n, 0]), float(part.hi_a[n, 0])) if a == i else
                            (float(part.lo_b[n, 0]), float(part.hi_b[n, 0])))
    assert heights == {(0.0, 0.25)}  # its lying body (from the mattress), not the standing legs and torso
    # not exempt from its bed: the lying body and the headboard (whose heights meet) are a collider pair
    bed = problem.index["bed"]
    pairs = {(int(k), frozenset((int(a), int(b)))) for part in problem.band_pairs.parts
             for k, a, b in zip(part.frames, part.a, part.b, strict=True)}
    assert (0, frozenset((i, bed))) in pairs
    assert not any(c.a == "patient" or c.b == "patient" for c in rounds.collisions)


def test_the_over_bed_table_reaches_over_the_lying_body_not_into_it(bay, rounds):
    """The over-bed table's top (0.85-0.9 m) is over the lying body (0.55-0.8 m): they meet in plan and not in
    height. A standing body there (legs from 0.55 m to 1.15 m) would be inside the top."""
    k = 0
    poses = rounds.snippet.poses[k]
    patient, table = poses["patient"], poses["table"]
    lying = bay.categories["patient"].lying
    body = pose_footprint(Footprint("box", size=(lying.length, lying.width)), *patient.position[:2], patient.body)
    top = pose_footprint(bay.categories["over-bed table"].footprint, *table.position[:2], table.orientation)
    assert body.polygon.intersection(top.polygon).area > 0.05
    assert check_snippet(rounds.snippet, bay, walks=False).passed
    standing = [b for b in bay.categories["patient"].bands if b.name == "legs"][0]
    assert patient.position[2] + standing.high > 0.85  # the standing legs would reach into the top


# -- the check -------------------------------------------------------------------------------------------------


def moved(snippet: Snippet, k: int, node_id: str, pose) -> Snippet:
    poses = [dict(frame) for frame in snippet.poses]
    poses[k][node_id] = pose
    return replace(snippet, poses=tuple(poses))


def test_the_check_passes_the_rounds(bay, rounds, motion):
    verdict = check_snippet(rounds.snippet, bay, motion)
    assert verdict.passed, format_verdict(verdict)
    assert verdict.samples > 100


def test_the_check_finds_a_patient_the_wrong_way_round_lifted_or_off_the_bed(bay, rounds):
    snippet = rounds.snippet
    p = snippet.poses[0]["patient"]
    turned = check_snippet(moved(snippet, 0, "patient", CharacterPose(p.position, p.body + math.pi, p.head)), bay,
                           walks=False)
    (head,) = [f for f in turned.failures if f.kind == "off-anchor"]
    assert head.instances == ("patient", "bed") and head.depth == pytest.approx(1.45, abs=0.01)
    assert "its head is 1.450 m from the head end of bed: it lies 180° off the way the bed lays it" in head.detail
    lifted = check_snippet(moved(snippet, 0, "patient", CharacterPose((*p.position[:2], 0.75), p.body, p.head)), bay,
                           walks=False)
    (off,) = [f for f in lifted.failures if f.kind == "off-anchor"]
    assert round(off.depth, 3) == 0.2 and "at z = 0.750 m for the mattress at 0.550 m" in off.detail
    # 0.2 m up, its lying body (0.75 to 1 m) is in the over-bed table's top (0.85 to 0.9 m) over it
    assert [(f.kind, f.instances) for f in lifted.failures if f.kind == "collision"] == [("collision", ("patient",
                                                                                                          "table"))]
    c, s = math.cos(p.body), math.sin(p.body)
    shifted = CharacterPose((p.position[0] - c * 0.3, p.position[1] - s * 0.3, p.position[2]), p.body, p.head)
    kinds = {f.kind for f in check_snippet(moved(snippet, 0, "patient", shifted), bay, walks=False).failures}
    assert {"off-anchor", "collision", "overhang"} <= kinds  # 0.3 m towards the head: into the headboard


def test_the_check_measures_the_lying_body_not_a_standing_one(bay):
    """Lying, a patient is its lying body: a nurse kneeling on the bed's foot end is in the patient's lying legs,
    which reach there; the standing body the patient would have at the bed's middle is 0.3 m clear of her."""
    frame = KeyframeDescription.build([("bed", "bed"), ("ann", "patient"), ("sue", "nurse")],
                                      [("ann", "bed", "lie on"), ("ann", "ann", "lying")])
    lie = bay.categories["bed"].lie
    poses = {"bed": ObjectPose((0.0, 0.0, 0.0), 0.0), "ann": CharacterPose((lie.offset[0], 0.0, 0.55), lie.turn),
             "sue": CharacterPose((0.6, 0.0, 0.25), math.pi)}  # kneeling on the bed's foot end (nurse and bed collide)
    verdict = check_snippet(Snippet("demo", "hospital bay", (frame,), (poses,)), bay, walks=False)
    (into,) = [f for f in verdict.failures if f.kind == "collision" and set(f.instances) == {"ann", "sue"}]
    assert into.detail.startswith("lying body of ann into")
    up = KeyframeDescription.build([("bed", "bed"), ("ann", "patient"), ("sue", "nurse")], [("ann", "ann", "standing")])
    standing = check_snippet(Snippet("demo", "hospital bay", (up,), (poses,)), bay, walks=False)
    assert not any(f.kind == "collision" and set(f.instances) == {"ann", "sue"} for f in standing.failures)


def test_status_and_relation_must_agree(bay, rounds):
    snippet = rounds.snippet
    frames = list(snippet.keyframes)
    frames[3] = KeyframeDescription(frames[3].nodes, frames[3].edges + tuple(
        KeyframeDescription.build([("patient", "patient")], [("patient", "patient", "lying")]).edges))
    verdict = check_snippet(replace(snippet, keyframes=tuple(frames)), bay, walks=False)
    described = [f for f in verdict.failures if f.kind == "description"]
    assert [(f.keyframe, f.detail.split(":")[0]) for f in described] == [(4, "lying needs a bed")]


# -- the animation ---------------------------------------------------------------------------------------------


def phases(track, rows):
    out = []
    for j in rows:
        if not out or out[-1] != track.labels[j]:
            out.append(track.labels[j])
    return out


def test_out_of_bed_it_gets_up_then_walks_and_into_bed_it_walks_then_lies_down(bay, rounds, motion):
    patient = motion.tracks["patient"]
    frames = motion.keyframe_frames
    up = range(frames[2], frames[3] + 1)   # keyframe 3 (in bed) to 4 (standing at the bedside)
    down = range(frames[3], frames[4] + 1)  # keyframe 4 to 5 (in bed again)
    assert phases(patient, up)[:4] == ["lying", "getting up", "standing", "walking"]
    walked = phases(patient, down)
    assert walked[-2:] == ["lying down", "lying"] and walked[-3] in ("walking", "standing")
    recline = patient.recline
    assert recline[frames[2]] == recline[frames[4]] == 1.0 and recline[frames[3]] == 0.0
    rising = [j for j in up if patient.labels[j] == "getting up"]
    assert all(np.diff(recline[rising]) <= 1e-12) and 0.0 < recline[rising[len(rising) // 2]] < 1.0
    assert len(rising) >= int(1.2 * motion.fps)  # it takes its time (1.5 s)
    # it walks from beside the bed, on the floor, clear of the bed's footprint
    first_step = next(j for j in up if patient.labels[j] == "walking")
    bed = rounds.snippet.poses[2]["bed"]
    outline = pose_footprint(bay.categories["bed"].footprint, *bed.position[:2], bed.orientation).polygon
    where = patient.positions[first_step]
    assert where[2] == 0.0 and not outline.contains(Point(where[:2]))
    assert outline.exterior.distance(Point(where[:2])) > 0.2  # its torso (0.2 m) clear of the bed's side
    # the keyframes themselves are the keyframes' poses
    for k, start in enumerate(frames):
        pose = rounds.snippet.poses[k]["patient"]
        assert patient.positions[start] == pytest.approx(pose.position)
        assert patient.yaw[start] == pytest.approx(pose.body)


def test_everyone_else_waits_while_it_gets_up(bay, rounds, motion):
    patient, nurse, visitor = (motion.tracks[i] for i in ("patient", "nurse", "visitor"))
    rising = [j for j in range(len(motion.times)) if patient.labels[j] == "getting up"]
    for other in (nurse, visitor):
        assert np.ptp(other.positions[rising], axis=0).max() == 0.0 and np.ptp(other.yaw[rising]) == 0.0


def test_nobody_lies_in_a_shipped_venue():
    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    snippet = read_snippet(ROOT / "tests" / "data" / "serve-food-posed.json")
    assert all(t.recline is None for t in animate(snippet, spec).tracks.values())


# -- what a user sees --------------------------------------------------------------------------------------------


def test_the_picture_draws_the_patient_lying_along_the_bed(bay, rounds, motion):
    k = 0
    rows = {i: np.array([*p.position, p.body if isinstance(p, CharacterPose) else p.orientation,
                         p.head if isinstance(p, CharacterPose) else 0.0])
            for i, p in rounds.snippet.poses[k].items()}
    categories = {n.id: bay.categories[n.category] for n in rounds.snippet.keyframes[k].nodes}
    lying = scene_marks(categories, rows, {"patient": ("bed", "lie")}, reclines={"patient": 1.0}, only={"patient"})
    upright = scene_marks(categories, rows, {}, only={"patient"})
    body = Polygon([m.points for m in lying if m.kind == "polygon" and m.zorder == 4][0])
    assert body.area == pytest.approx(1.75 * 0.5, rel=1e-6)
    assert [m.kind for m in upright if m.zorder == 4] == ["circle"]
    # the head's disk at the head end: 0.725 m behind the body's centre, towards the headboard
    (head,) = [m for m in lying if m.kind == "circle"]
    patient = rounds.snippet.poses[k]["patient"]
    back = np.array(patient.position[:2]) - 0.725 * np.array([math.cos(patient.body), math.sin(patient.body)])
    assert head.points[0] == pytest.approx(tuple(back), abs=1e-9)


def test_the_gltf_lays_the_figure_down_and_validates(bay, rounds, motion, tmp_path):
    data = gltf.export_glb(rounds.snippet, bay, motion)
    path = tmp_path / "rounds.glb"
    path.write_bytes(data)
    assert_valid(path, required=False)
    glb = Glb(data)
    times, values = glb.sample(glb.animation())
    hips = glb.world_matrices(glb.node_index("hips", id="patient"), values, len(times), {})
    hip_height = rig_for(bay, "patient").rest[0, 2]
    for k, standing in ((0, False), (3, True)):
        j = int(motion.keyframe_frames[k])
        up = hips[j, :3, 1]  # the hips' +Y (y-up): the body's axis from the feet up
        pose = rounds.snippet.poses[k]["patient"]
        if standing:
            assert up == pytest.approx([0, 1, 0], abs=1e-5)
            continue
        # lying: the body's axis horizontal, from the feet towards the head end (behind the way it faces)
        head_way = np.array([-math.cos(pose.body), 0.0, math.sin(pose.body)])  # (x, z, -y) of -forward
        assert up == pytest.approx(head_way, abs=1e-5)
        feet = np.array(pose.position) + 0.875 * np.array([math.cos(pose.body), math.sin(pose.body), 0.0])
        # the pivot as high over the mattress as the skinned body reaches behind its bones (its torso's half depth)
        feet_y_up = np.array([feet[0], 0.55 + 0.12, -feet[1]])
        assert hips[j, :3, 3] == pytest.approx(feet_y_up + head_way * hip_height, abs=1e-5)
    # the body rests on the mattress while it lies: its lowest skinned vertex (from the file) at it, within 2 cm
    # over it (8 cm before the pivot followed the skinned body: it was the cylinder figures' 0.2 m torso radius)
    mattress = bay.categories["bed"].lie.height
    lying = np.flatnonzero((np.nan_to_num(motion.tracks["patient"].recline) >= 1.0) & motion.tracks["patient"].visible)
    assert len(lying) > 100
    lowest = glb.skinned_vertices("patient", lying)[..., 2].min(axis=1) - motion.tracks["bed"].positions[lying, 2]
    assert lowest.min() > mattress - 0.002 and lowest.max() < mattress + 0.02, (lowest.min(), lowest.max())
    plain = gltf.export_glb(read_snippet(ROOT / "tests" / "data" / "serve-food-posed.json"),
                            load_spec(ROOT / "specs" / "restaurant.yaml"))
    assert plain == gltf.export_glb(read_snippet(ROOT / "tests" / "data" / "serve-food-posed.json"),
                                    load_spec(ROOT / "specs" / "restaurant.yaml"))


def test_the_keyframes_only_gltf_lays_it_down_too(bay, rounds):
    samples = gltf.keyframe_samples(rounds.snippet, spec=bay)
    assert samples.tracks["patient"].recline.tolist() == [1.0, 1.0, 1.0, 0.0, 1.0]
    assert samples.tracks["nurse"].recline is None
    assert gltf.keyframe_samples(rounds.snippet).tracks["patient"].recline is None


@pytest.fixture(scope="module")
def page(bay, rounds, motion, tmp_path_factory):
    path = tmp_path_factory.mktemp("lying") / "rounds.html"
    path.write_text(viewer.render_html(rounds.snippet, bay, motion), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def browser():
    from chromium import headless_chromium
    yield from headless_chromium("snippet-lying-", flags=("--window-size=1200,800", "--enable-unsafe-swiftshader"))


def test_the_page_shows_the_patient_lying_and_standing(browser, page, bay, rounds, motion):
    """The patient's articulated figure (its skeleton from app/export/skeleton.py, skinned in three.js) lies along
    the bed on the mattress at the keyframes it lies in, and stands on the floor at the one it is up."""
    browser.get(page.as_uri())
    deadline = time.monotonic() + 30
    while not browser.execute_script("return !!(document.body && document.body.dataset.ready)"):
        assert time.monotonic() < deadline, browser.get_log("browser")
        time.sleep(0.1)
    assert browser.execute_script("return snippetViewer.webgl") is True
    joints = skeleton.world_joints(skeleton.motions(rounds.snippet, bay, motion)["patient"])
    mattress = bay.categories["bed"].lie.height
    stature = bay.categories["patient"].height
    for k, lying in ((0, True), (3, False), (4, True)):
        frame = int(motion.keyframe_frames[k])
        t = float(motion.times[frame])
        box = browser.execute_script(f"snippetViewer.seek({t}); return snippetViewer.figureBox('patient')")
        bones = np.array(browser.execute_script("return snippetViewer.bones('patient')"))
        assert np.linalg.norm(bones - joints[frame], axis=1).max() < 0.01  # the page's skeleton is the exported one
        extent = np.array(box[3:]) - np.array(box[:3])
        if lying:  # the body along the bed, thin, on the mattress
            assert max(extent[:2]) > 0.8 * stature and extent[2] < 0.45, (k, box)
            # on it, not in it nor over it: the skinned back within 2 cm over the mattress
            assert mattress - 0.005 < box[2] < mattress + 0.02, (k, box, mattress)
        else:  # on its feet: as tall as it is, the soles on the floor
            assert extent[2] == pytest.approx(stature, abs=0.12) and box[2] == pytest.approx(0.0, abs=0.02), (k, box)
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []


# -- through the command line ----------------------------------------------------------------------------------


def test_instantiate_and_check_the_hand_written_rounds(tmp_path, capsys):
    out = tmp_path / "rounds.json"
    assert main(["instantiate", str(ROUNDS), "--spec", str(BAY), "-o", str(out), "--seed", "1", "--quiet"]) == 0
    capsys.readouterr()
    assert main(["check", str(out), "--spec", str(BAY), "--json"]) == 0
    verdict = json.loads(capsys.readouterr().out)
    assert verdict["passed"] and verdict["keyframes"] == 5 and verdict["samples"] > 100
    snippet = read_snippet(out)
    assert snippet.poses[0]["patient"].position[2] == pytest.approx(0.55)
    # the same patient made to stand in its bed: a failure the check names, exit 1
    bad = tmp_path / "bad.json"
    data = json.loads(out.read_text())
    data["poses"][0]["patient"]["position"][2] = 0.0
    bad.write_text(json.dumps(data))
    assert main(["check", str(bad), "--spec", str(BAY), "--keyframes-only"]) == 1
    assert "off-anchor" in capsys.readouterr().out


def test_instantiate_is_deterministic_with_a_lying_patient(bay):
    keyframes = read_snippet(ROUNDS).keyframes
    a = instantiate(compile_constraints(bay, keyframes), seed=3, iterations=400).snippet
    b = instantiate(compile_constraints(bay, keyframes), seed=3, iterations=400).snippet
    c = instantiate(compile_constraints(bay, keyframes), seed=4, iterations=400).snippet
    assert a == b and a.poses[0]["bed"] != c.poses[0]["bed"]
