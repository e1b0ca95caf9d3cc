"""Real scenes (section 7.4): reading and checking scene files, pinned instances in the solver, locks in the
generator, and `snippet run --scene` end to end."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.scene import SceneError, attaching_categories, locks_for, read_scene, scene_from_dict
from constraints.compiler import compile_constraints
from dsl.spec import load_spec
from generator.sampling import Locks, Sampler
from snippet.model import CharacterPose, KeyframeDescription, ObjectPose
from solver.pipeline import instantiate

ROOT = Path(__file__).resolve().parent.parent
RESTAURANT = load_spec(ROOT / "specs" / "restaurant.yaml")
EXAMPLE = ROOT / "examples" / "scenes" / "restaurant-corner.json"


def example() -> dict:
    return json.loads(EXAMPLE.read_text())


def test_the_example_scene_becomes_a_fixed_partial_graph_with_its_poses():
    scene = read_scene(EXAMPLE, RESTAURANT)
    g = scene.partial_graph()
    assert {n.id for n in g.nodes} == {"real-table", "real-chair-1", "real-chair-2", "me"}
    assert all(n.fixed for n in g.nodes) and all(e.fixed for e in g.edges)
    assert {c for e in g.edges for c in e.categories} == {"sit on", "sitting", "on the side of"}
    assert scene.poses()["me"] == CharacterPose((0.55, 0.5, 0.0), 0.0, 0.0)
    assert scene.poses()["real-chair-2"] == ObjectPose((1.85, 0.5, 0.0), 3.14159)


def _error(data: dict) -> str:
    with pytest.raises(SceneError) as info:
        scene_from_dict(data, RESTAURANT, "room.json")
    return str(info.value)


def test_an_unknown_category_names_the_entry_and_lists_the_known_ones():
    data = example()
    data["instances"][2]["category"] = "sofa"
    message = _error(data)
    assert message.startswith("room.json: $.instances[2] ('real-chair-2'): unknown category 'sofa'")
    assert "chair" in message and "waitress" in message


def test_overlapping_real_instances_are_reported_with_the_entry():
    data = example()
    data["instances"][2]["position"] = [1.4, 0.5, 0.0]  # the second chair inside the table
    message = _error(data)
    assert "$.instances[2] ('real-chair-2')" in message and "overlaps 'real-table'" in message
    assert "cm" in message


def test_a_sitter_on_its_chair_is_no_overlap():
    data = example()
    assert read_scene(EXAMPLE, RESTAURANT).ids == {i["id"] for i in data["instances"]}


@pytest.mark.parametrize("change, expected", [
    (lambda d: d["instances"][0].update(position=[9.0, 0.0, 0.0]), "outside the room"),
    (lambda d: d["instances"][3].update(orientation=0.0), "is a character"),
    (lambda d: d["instances"][0].pop("orientation"), "is an object"),
    (lambda d: d["instances"].append(dict(d["instances"][0])), "used by an earlier instance"),
    (lambda d: d["relations"].append({"source": "me", "target": "ghost", "categories": ["look at"]}),
     "'ghost' is not one of the scene's instances"),
    (lambda d: d["relations"].append({"source": "me", "target": "real-table", "categories": ["dance"]}),
     "unknown relation 'dance'"),
    (lambda d: d["relations"].append({"source": "me", "target": "real-table", "categories": ["sitting"]}),
     "is a status"),
    (lambda d: d["relations"].append({"source": "real-table", "target": "me", "categories": ["hold"]}),
     "does not allow 'hold' from a table to a customer"),
    (lambda d: d.update(venue="kitchen"), "the spec is of the 'restaurant'"),
    (lambda d: d["instances"][1].update(extra=1), "unknown field 'extra'; the fields here are: 'id', 'category'"),
    (lambda d: d.update(format="activity-snippets/snippet"), "must be 'activity-snippets/scene' here"),
    (lambda d: d["instances"][0].update(orientation=float("nan")), "orientation must be finite"),
    (lambda d: d["instances"][0].update(position=[1.2, float("inf"), 0.0]), "position must be finite"),
    (lambda d: d["instances"][0].update(position=[3.8, 2.7, 0.0]), "footprint reaches outside the room"),
    (lambda d: d["instances"][0].update(position=[1.2, 0.5, -2.0]), "its z must be 0"),
    (lambda d: d["instances"][3].update(position=[0.55, 0.5, 1.5]), "its z must be 0"),
    (lambda d: d["instances"][3].update(position=[0.0, -0.5, 0.0]), "from the seat of 'real-chair-1' ('sit on')"),
    (lambda d: (d["instances"].append({"id": "plate", "category": "plate", "position": [3.0, 2.0, 0.0],
                                       "orientation": 0.0}),
                d["relations"].append({"source": "me", "target": "plate", "categories": ["hold"]})),
     "$.instances[4] ('plate'): is 2.73 m from the nearest hand of 'me' ('hold')"),
    (lambda d: (d["instances"].append({"id": "plate", "category": "plate", "position": [1.2, 0.5, 0.4],
                                       "orientation": 0.0}),
                d["relations"].append({"source": "plate", "target": "real-table", "categories": ["above"]})),
     "is not on the top of 'real-table' ('above')"),
])
def test_bad_scenes_get_one_message_naming_what_and_where(change, expected):
    data = copy.deepcopy(example())
    change(data)
    assert expected in _error(data)


def test_invalid_json_is_reported_at_its_line(tmp_path):
    path = tmp_path / "room.json"
    path.write_text('{"venue": "restaurant",\n  "instances": [,]}')
    with pytest.raises(SceneError, match=r"room.json:2:\d+: not valid JSON"):
        read_scene(path, RESTAURANT)


# -- the solver keeps pinned instances ----------------------------------------------------------------------


def test_pinned_instances_stay_exactly_and_what_they_carry_follows():
    g = KeyframeDescription.build(
        [("table", "table"), ("chair", "chair"), ("c", "customer"), ("w", "waiter"), ("p", "plate")],
        [("c", "chair", "sit on"), ("c", "c", "sitting"), ("w", "p", "hold"), ("w", "c", "talk to"),
         ("w", "table", "on the side of")])
    compiled = compile_constraints(RESTAURANT, [g, g])
    pins = {"table": ObjectPose((1.5, -1.0, 0.0), 0.3), "chair": ObjectPose((0.7, -1.2, 0.0), 0.3),
            "w": CharacterPose((2.2, -0.4, 0.0), 2.0, 0.4)}
    result = instantiate(compiled, seed=0, iterations=300, pinned=pins)
    for frame in result.snippet.poses:
        for node_id, pose in pins.items():
            assert frame[node_id] == pose
        # the sitter sits on the pinned chair, the held plate is at the pinned waiter's hand
        assert math.dist(frame["c"].position[:2], frame["chair"].position[:2]) < 0.3
        assert math.dist(frame["p"].position[:2], frame["w"].position[:2]) < 0.5
    # with pins no centre furniture is fixed at the origin; without them the table (the centre category) is
    from solver.problem import Problem

    assert Problem(compiled, pinned={(0, "w"): (2.2, -0.4, 0.0, 2.0, 0.4)}).centre is None
    assert Problem(compiled).centre == compiled.instances.index("table")


def test_pinning_per_keyframe_lets_an_instance_move_between_keyframes():
    g = KeyframeDescription.build([("table", "table"), ("w", "waiter")], [("w", "table", "on the side of")])
    compiled = compile_constraints(RESTAURANT, [g, g])
    a, b = CharacterPose((1.0, 1.0, 0.0), 0.0, 0.0), CharacterPose((-1.0, 1.5, 0.0), 1.0, 0.2)
    result = instantiate(compiled, seed=0, iterations=100, pinned=[{"w": a}, {"w": b}])
    assert result.snippet.poses[0]["w"] == a and result.snippet.poses[1]["w"] == b


# -- the generator never acts for locked nodes ----------------------------------------------------------------


def _out_edges(frame: KeyframeDescription, node: str) -> set:
    return {(e.target, c) for e in frame.edges if e.source == node for c in e.categories}


def test_locked_nodes_are_kept_and_their_outgoing_edges_untouched(tiny_model):
    """Over many samples: a locked node is in every keyframe with exactly the outgoing edges it started with,
    and nothing the model adds holds it; unlocked, the same nodes do change (so the test can fail)."""
    model = tiny_model.model
    label = "serve food"
    sampler = Sampler(model, label, 0)
    first = sampler.sample(1).keyframes[0]
    locked = {n.id for n in first.nodes[:3]}
    locks = Locks(frozenset(locked), attaching_categories(RESTAURANT))
    changed_without = 0
    for seed in range(12):
        history = [first]
        locked_run = Sampler(model, label, seed).sample(6, history=history, locks=locks)
        for frame in locked_run.keyframes:
            for node in locked:
                assert node in frame
                assert _out_edges(frame, node) == _out_edges(first, node)
                assert not any(e.target == node and "hold" in e.categories for e in frame.edges
                               if (e.source, e.target) not in {(x.source, x.target) for x in first.edges})
        free_run = Sampler(model, label, seed).sample(6, history=history)
        changed_without += any(node not in frame or _out_edges(frame, node) != _out_edges(first, node)
                               for frame in free_run.keyframes for node in locked)
    assert changed_without > 0


def test_locks_for_a_scene_cover_its_instances_and_the_attaching_edges():
    scene = read_scene(EXAMPLE, RESTAURANT)
    locks = locks_for(scene, RESTAURANT, extra={"player"})
    assert locks.nodes == scene.ids | {"player"}
    assert locks.attaching == {"hold"}
    assert not locks.allows("me", "real-table", "look at")  # a real person's own edge
    assert not locks.allows("waiter-1", "real-table", "hold")  # nobody picks up real furniture
    assert locks.allows("waiter-1", "me", "talk to")  # a virtual waiter may talk to a real customer


# -- snippet run --scene --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def scene_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("scene") / "out"
    code = main(["run", "--activity", "serve food", "--scene", str(EXAMPLE), "--iterations", "400",
                 "--max-keyframes", "5", "--quiet", "-o", str(out)])
    assert code == 0
    return out


def test_run_with_a_scene_keeps_real_instances_where_they_were_measured(scene_run):
    scene = read_scene(EXAMPLE, RESTAURANT)
    snippet = json.loads((scene_run / "snippet.json").read_text())
    measured = json.loads(EXAMPLE.read_text())["instances"]
    for frame, poses in zip(snippet["keyframes"], snippet["poses"], strict=True):
        fixed = {n["id"] for n in frame["nodes"] if n.get("fixed")}
        assert fixed == scene.ids  # every real instance in every keyframe, marked; nothing virtual marked
        for entry in measured:
            pose = poses[entry["id"]]
            assert pose["position"] == entry["position"]
            assert pose.get("orientation", pose.get("body")) == entry.get("orientation", entry.get("body"))
        # real instances do what they did: their own edges are the scene's relations, nothing more
        edges = {(e["source"], e["target"], c) for e in frame["edges"] for c in e["categories"]}
        real_out = {t for t in edges if t[0] in scene.ids}
        assert real_out == {(r["source"], r["target"], c) for r in json.loads(EXAMPLE.read_text())["relations"]
                            for c in r["categories"]}
    assert any(len(f["nodes"]) > len(scene.ids) for f in snippet["keyframes"])  # virtual ones were added
    report = json.loads((scene_run / "report.json").read_text())
    assert report["scene"]["real"] == sorted(scene.ids)
    assert report["scene"]["file"] == "examples/scenes/restaurant-corner.json"


def test_the_viewer_and_the_gltf_file_mark_real_instances(scene_run):
    from pygltflib import GLTF2

    html = (scene_run / "snippet.html").read_text()
    assert '"real": true' in html or '"real":true' in html
    gltf = GLTF2().load_binary(str(scene_run / "snippet.glb"))
    marks = {n.name: n.extras.get("real") for n in gltf.nodes if n.extras and "real" in n.extras}
    assert marks["me"] is True and marks["real-table"] is True
    assert any(v is False for v in marks.values())


def test_a_bad_scene_file_is_one_message_exit_2_and_no_folder(tmp_path, capsys):
    data = example()
    data["instances"][0]["category"] = "sofa"
    path = tmp_path / "room.json"
    path.write_text(json.dumps(data))
    out = tmp_path / "out"
    assert main(["run", "--activity", "serve food", "--scene", str(path), "--quiet", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "unknown category 'sofa'" in err and "Traceback" not in err and err.count("\n") == 1
    assert not out.exists()


def test_a_real_instance_the_activity_never_has_is_reported(tmp_path, capsys):
    data = example()
    data["instances"].append({"id": "bottle", "category": "bottle", "position": [1.2, 0.5, 0.76],
                              "orientation": 0.0})
    path = tmp_path / "room.json"
    path.write_text(json.dumps(data))
    assert main(["run", "--activity", "serve food", "--scene", str(path), "--quiet",
                 "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "fixed node 'bottle'" in err and "never takes part in 'serve food'" in err


def test_scene_positions_are_checked_as_numbers():
    data = example()
    data["instances"][0]["position"] = [0.0, "x", 0.0]
    assert "$.instances[0].position[1]" in _error(data)


def test_an_item_on_a_real_table_at_its_top_is_accepted():
    data = example()
    top = RESTAURANT.categories["table"].tops
    height = next(iter(top.values())).height
    data["instances"].append({"id": "plate", "category": "plate", "position": [1.3, 0.6, height],
                              "orientation": 0.0})
    data["relations"].append({"source": "plate", "target": "real-table", "categories": ["above"]})
    scene = scene_from_dict(data, RESTAURANT, "room.json")
    assert scene.poses()["plate"].position == (1.3, 0.6, height)


def test_top_down_pictures_label_real_instances():
    from app.export.render import scene_marks

    categories = {"me": RESTAURANT.categories["customer"], "w": RESTAURANT.categories["waiter"]}
    poses = {"me": np.zeros(5), "w": np.array([1.0, 0.0, 0.0, 0.0, 0.0])}
    texts = {m.text for m in scene_marks(categories, poses, {}, real=frozenset({"me"})) if m.kind == "text"}
    assert texts == {"me (real)", "w"}
