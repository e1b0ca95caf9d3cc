"""The exported bodies judged from the .glb alone (tests/bodies.py reads the joints back with tests/gltf_tools.py):
sitters on their seats with their feet on the floor, standing and walking feet on the floor, no sliding during a
step, no foot faster than a swing (tests/bodies.py's FOOT_SPEED times the walker's pace), the holding hand at the
item, no joint under the floor; and the judge can fail."""

import json

import numpy as np
import pytest

from app.animation import animate
from app.export import gltf
from constraints.compiler import compile_constraints
from dsl.spec import load_spec
from snippet.io import read_snippet
from snippet.resources import reference_problems
from solver.pipeline import instantiate
from tests.bodies import FOOT_SPEED, measure, summary, swings
from tests.gltf_tools import Glb

BOUNDS = {"pelvis": 0.03, "sitting_feet": 0.02, "standing_feet": 0.02, "slide": 0.02, "holding": 0.03}


def _judged(snippet, spec):
    animation = animate(snippet, spec)
    return measure(Glb(gltf.export_glb(snippet, spec, animation)), animation, spec)


def _meets_the_bounds(values):
    for name, bound in BOUNDS.items():
        if values[name]:
            assert np.abs(values[name]).max() < bound, (name, summary(values)[name])
    assert min(values["lowest_joint"]) >= -1e-4
    assert all(share == 1.0 for share in values["walking_support"])
    assert min(values["upright_hips"]) > 0.75  # 0.9 m standing tall: knees at most a little bent
    if values["facing"]:
        assert max(values["facing"]) < 1e-3
    if values["foot_speed"]:  # no foot jumps: serve-food's waitress moved her right foot 0.33 m in 0.05 s (5.5x)
        assert max(values["foot_speed"]) < FOOT_SPEED, summary(values)["foot_speed"]


@pytest.fixture(scope="module")
def serve_food():
    return read_snippet("tests/data/serve-food-posed.json"), load_spec("specs/restaurant.yaml")


def test_serve_food_bodies_meet_the_bounds(serve_food):
    values = _judged(*serve_food)
    # two sitters over most of the snippet, a waitress who walks, stands and carries two plates
    assert len(values["pelvis"]) > 800 and len(values["slide"]) > 20 and len(values["holding"]) > 200
    assert len(values["standing_feet"]) > 50
    assert len(values["foot_speed"]) > 40  # the waitress's swings
    _meets_the_bounds(values)


@pytest.mark.parametrize("name", ["barber-service", "cook-onion-soup", "presentation"])
def test_reference_problems_bodies_meet_the_bounds(name):
    problem = next(p for p in reference_problems() if p.name == name)
    spec = load_spec(problem.spec)
    keyframes = read_snippet(problem.keyframes)
    result = instantiate(compile_constraints(spec, keyframes.keyframes), seed=0, iterations=40,
                         label=keyframes.label, source=keyframes.source)
    values = _judged(result.snippet, spec)
    assert len(values["lowest_joint"]) >= 2
    _meets_the_bounds(values)


def test_the_judge_sees_a_body_that_floats_and_a_hand_that_lets_go(serve_food, tmp_path):
    """The bounds above could fail: the same file with a sitter's hips raised 10 cm and the waitress drifting
    off her path (1 cm a sample, from half a metre) fails them, as read back from the edited file: the pelvis off
    the seat, the hand off the plate, the feet sliding during their steps."""
    snippet, spec = serve_food
    animation = animate(snippet, spec)
    data = gltf.export_glb(snippet, spec, animation)
    glb = Glb(data)
    document = glb.json
    for name in ("customer1", "waitress"):
        hips = glb.node_index("hips", id=name)
        channel = next(c for c in document["animations"][0]["channels"]
                       if c["target"] == {"node": hips, "path": "translation"})
        accessor = document["animations"][0]["samplers"][channel["sampler"]]["output"]
        values = glb.accessor(accessor).copy()
        if name == "customer1":
            values[:, 1] += 0.1
        else:
            values[:, 0] += 0.5 + 0.01 * np.arange(len(values))  # the whole waitress, drifting
        view = document["bufferViews"][document["accessors"][accessor]["bufferView"]]
        blob = bytearray(glb.blob)
        start = view.get("byteOffset", 0) + document["accessors"][accessor].get("byteOffset", 0)
        blob[start:start + values.nbytes] = values.astype(np.float32).tobytes()
        glb.blob = bytes(blob)
    judged = measure(glb, animation, spec)
    assert max(judged["pelvis"]) > 0.09 and min(judged["holding"]) > 0.15 and max(judged["slide"]) > 0.05
    # the waitress's leg kicked forward for one sample while she stands (her thigh turned a radian): a jump
    thigh = glb.node_index("rightUpperLeg", id="waitress")
    channel = next(c for c in document["animations"][0]["channels"]
                   if c["target"] == {"node": thigh, "path": "rotation"})
    accessor = document["animations"][0]["samplers"][channel["sampler"]]["output"]
    waitress = animation.tracks["waitress"]
    standing = [j for j, label in enumerate(waitress.labels) if label == "standing" and waitress.visible[j]]
    values = glb.accessor(accessor).copy()
    values[standing[len(standing) // 2]] = [np.sin(0.5), 0.0, 0.0, np.cos(0.5)]
    start = document["bufferViews"][document["accessors"][accessor]["bufferView"]].get("byteOffset", 0) + \
        document["accessors"][accessor].get("byteOffset", 0)
    blob = bytearray(glb.blob)
    blob[start:start + values.nbytes] = values.astype(np.float32).tobytes()
    glb.blob = bytes(blob)
    kicked = [s for s in swings(glb, animation) if s["character"] == "waitress"]
    assert max(s["speed"] / s["pace"] for s in kicked) > FOOT_SPEED
    assert json.dumps(summary(judged))  # the summary is plain data
