"""glTF export: the Khronos validator finds no errors, pygltflib reads back what was written (nodes, keyframe
times, poses in y-up, visibility), the meshes have the spec's sizes and face outwards, the bytes are
deterministic, and `snippet export` handles bad input with one message."""

import json
import math
from pathlib import Path

import numpy as np
import pygltflib
import pytest

from app.cli import main
from app.export import gltf
from app.export.skeleton import BONES
from constraints.compiler import compile_constraints
from dsl.spec import load_spec
from snippet.io import atomic_write_bytes, read_snippet, write_snippet
from snippet.model import CharacterPose
from snippet.resources import reference_problems
from solver.pipeline import instantiate
from tests.gltf_tools import Glb, assert_valid, validate

ROOT = Path(__file__).resolve().parent.parent
POSED = ROOT / "tests" / "data" / "serve-food-posed.json"


def _posed(example: str, spec_path: str, iterations: int = 300):
    spec = load_spec(spec_path)
    keyframes = read_snippet(ROOT / "examples" / example)
    result = instantiate(compile_constraints(spec, keyframes.keyframes), seed=0, iterations=iterations,
                         label=keyframes.label, source=keyframes.source)
    return result.snippet, spec


@pytest.fixture(scope="module")
def serve_food():
    """examples/serve-food.json as instantiated (`snippet instantiate ... --seed 0`): plate2 is absent from the
    first three keyframes."""
    return read_snippet(POSED), load_spec("specs/restaurant.yaml")


@pytest.fixture(scope="module")
def serve_food_glb(serve_food, tmp_path_factory):
    snippet, spec = serve_food
    path = tmp_path_factory.mktemp("glb") / "serve-food.glb"
    atomic_write_bytes(path, gltf.export_glb(snippet, spec))
    return path


def test_khronos_validator_finds_no_errors_nor_warnings(serve_food, serve_food_glb):
    report = assert_valid(serve_food_glb)
    snippet, spec = serve_food
    characters = [i for i in snippet.instance_ids if spec.categories[_category(snippet, i)].is_character]
    info = report["info"]
    # the whole snippet, one per character, one per status span
    assert info["animationCount"] > 1 + len(characters) and info["totalTriangleCount"] > 100


def test_the_validator_does_catch_a_broken_file(serve_food, tmp_path):
    """The zero-errors check above could fail: a non-unit rotation quaternion is an error."""
    snippet, spec = serve_food
    data = gltf.export_glb(snippet, spec)
    length = int.from_bytes(data[12:16], "little")
    document = json.loads(data[20:20 + length])
    document["nodes"][1]["rotation"] = [0.0, 0.9, 0.0, 0.9]
    text = json.dumps(document, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    blob = data[20 + length:]
    broken = (b"glTF" + (2).to_bytes(4, "little") + (12 + 8 + len(text) + len(blob)).to_bytes(4, "little")
              + len(text).to_bytes(4, "little") + b"JSON" + text + blob)
    path = tmp_path / "broken.glb"
    path.write_bytes(broken)
    report = validate(path)
    assert report["issues"]["numErrors"] >= 1
    assert any(m["pointer"].startswith("/nodes/1/rotation") for m in report["issues"]["messages"] if m["severity"] == 0)


def _accessor(document: pygltflib.GLTF2, index: int) -> np.ndarray:
    accessor = document.accessors[index]
    view = document.bufferViews[accessor.bufferView]
    blob = document.binary_blob()
    dtype = {5126: np.float32, 5123: np.uint16, 5125: np.uint32}[accessor.componentType]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[accessor.type]
    start = view.byteOffset + (accessor.byteOffset or 0)
    values = np.frombuffer(blob, dtype=dtype, count=accessor.count * width, offset=start)
    return values.reshape(accessor.count, width) if width > 1 else values


def _channels(document, node_index):
    animation = document.animations[0]
    return {c.target.path: animation.samplers[c.sampler] for c in animation.channels if c.target.node == node_index}


def test_reloads_with_one_node_per_instance_and_keyframe_times(serve_food, serve_food_glb):
    snippet, spec = serve_food
    document = pygltflib.GLTF2().load(str(serve_food_glb))
    names = [n.name for n in document.nodes]
    ids = snippet.instance_ids
    characters = [i for i in ids if spec.categories[_category(snippet, i)].is_character]
    # floor, walls, a node per instance, a joint per bone and a body per character
    assert len(document.nodes) == 2 + len(ids) + len(characters) * (len(BONES) + 1)
    assert all(names.count(i) == 1 for i in ids) and names.count("hips") == len(characters)
    assert sorted(n for n in names if n.endswith(" body")) == sorted(f"{c} body" for c in characters)
    scene = document.scenes[document.scene]
    assert {document.nodes[i].name for i in scene.nodes} == {"floor", "walls", *ids, *(f"{c} body" for c in characters)}
    assert [s.name for s in document.skins] == characters and all(len(s.joints) == len(BONES) for s in document.skins)
    # the walls stand outside the room's outline, cut away at WALL_HEIGHT, with the door a gap between two pieces
    walls = next(n for n in document.nodes if n.name == "walls")
    mesh = document.meshes[walls.mesh]
    assert len(mesh.primitives) == len(spec.room.walls().segments) == 5 and walls.extras["doors"] == 1
    points = np.concatenate([_accessor(document, p.attributes.POSITION) for p in mesh.primitives]).astype(float)
    hx, hy = spec.room_size[0] / 2, spec.room_size[1] / 2
    x, height, z = points.T  # y-up: the room's y is -z
    assert np.all((np.abs(x) >= hx - 1e-6) | (np.abs(z) >= hy - 1e-6))  # nothing inside the room
    assert height.min() == 0.0 and height.max() == pytest.approx(gltf.WALL_HEIGHT)
    door = spec.room.doors[0]
    south = points[np.abs(z - (-door.at[1])) < gltf.WALL_THICKNESS + 1e-6]  # the south wall's pieces
    assert not np.any(np.abs(south[:, 0] - door.at[0]) < door.width / 2 - 1e-6)  # nothing across the door
    keyframe_times = np.arange(len(snippet.keyframes)) * gltf.SECONDS_PER_KEYFRAME
    assert scene.extras["keyframe_times"] == keyframe_times.tolist()
    for sampler in document.animations[0].samplers:
        assert _accessor(document, sampler.input).tolist() == keyframe_times.tolist()


def _category(snippet, node_id):
    return next(f.node(node_id).category for f in snippet.keyframes if node_id in f)


def _heading(q) -> float:
    """The project's yaw of the forward (+x) axis of a y-up rotation ``(x, y, z, w)``."""
    x, y, z, w = q
    forward = np.array([1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w)])  # y-up
    return math.atan2(-forward[2], forward[0])


def test_translation_rotation_and_head_match_the_poses_in_y_up(serve_food, serve_food_glb):
    """Objects: their node's translation and yaw are the pose's. Characters: the hips stand over the position (or
    sit on the seat), the chest faces the body's yaw and the head the body's plus the head's (the joints' world
    rotations, composed from the file's node hierarchy)."""
    snippet, spec = serve_food
    document = pygltflib.GLTF2().load(str(serve_food_glb))
    glb = Glb.read(serve_food_glb)
    index = {n.name: i for i, n in enumerate(document.nodes)}
    checked = 0
    for k, poses in enumerate(snippet.poses):
        for node_id, pose in poses.items():
            x, y, z = pose.position
            if isinstance(pose, CharacterPose):
                times, values = glb.sample(glb.animation())
                cache = {}
                for bone, yaw in (("chest", pose.yaw), ("head", pose.yaw + pose.head)):
                    world = glb.world_matrices(glb.node_index(bone, id=node_id), values, len(times), cache)[k]
                    forward = world[:3, 0]
                    assert math.isclose(math.cos(math.atan2(-forward[2], forward[0]) - yaw), 1.0, abs_tol=1e-6)
                hips = glb.world_matrices(glb.node_index("hips", id=node_id), values, len(times), cache)[k, :3, 3]
                seated = any(link_child == node_id for link_child in _seated(snippet, spec, k))
                if not seated:
                    np.testing.assert_allclose(hips[[0, 2]], [x, -y], atol=1e-5)
                    assert 0.75 < hips[1] < 0.92
                else:
                    assert hips[1] == pytest.approx(spec.categories["chair"].seat.height, abs=0.03)
                checked += 1
                continue
            channels = _channels(document, index[node_id])
            translation = _accessor(document, channels["translation"].output)[k]
            np.testing.assert_allclose(translation, [x, z, -y], atol=1e-6)
            yaw = pose.yaw
            q = _accessor(document, channels["rotation"].output)[k]
            # a yaw about +z is a turn about glTF's +Y: forward +x goes to (cos, 0, -sin) = project (cos, sin, 0)
            assert abs(q[0]) < 1e-7 and abs(q[2]) < 1e-7
            assert math.isclose(math.cos(_heading(q)), math.cos(yaw), abs_tol=1e-5)
            assert math.isclose(math.sin(_heading(q)), math.sin(yaw), abs_tol=1e-5)
            checked += 1
    assert checked == sum(len(p) for p in snippet.poses)


def _seated(snippet, spec, k):
    from dsl.descriptions import attachments

    return [link.child for link in attachments(spec, snippet.keyframes, k) if link.anchor == "seat"]


@pytest.fixture(scope="module")
def serve_food_animated(serve_food, tmp_path_factory):
    from app.animation import animate

    snippet, spec = serve_food
    path = tmp_path_factory.mktemp("glb") / "serve-food-animated.glb"
    atomic_write_bytes(path, gltf.export_glb(snippet, spec, animate(snippet, spec)))
    return path


def test_characters_carry_their_statuses_and_the_time_range(serve_food, serve_food_animated):
    snippet, spec = serve_food
    document = pygltflib.GLTF2().load(str(serve_food_animated))
    scene = document.scenes[document.scene]
    # the whole snippet: to the end of the last keyframe's hold
    assert scene.extras["start"] == 0.0 and scene.extras["end"] > scene.extras["keyframe_times"][-1]
    assert scene.extras["fps"] == 20.0
    customer = next(n for n in document.nodes if n.name == "customer1")
    spans = customer.extras["statuses"]
    eating = [s for s in spans if s["status"] == "eating"]
    # keyframes 3-5 and 7 (0-based) have customer1 eating: two spans, each a clip of its own named by the status
    assert [k for k, f in enumerate(snippet.keyframes) if "eating" in f.statuses("customer1")] == [3, 4, 5, 7]
    assert len(eating) == 2 and all(s["start"] < s["end"] for s in spans)
    names = [a.name for a in document.animations]
    assert names[0] == snippet.label and "customer1" in names and "waitress" in names
    assert "customer1 eating" in names and "customer1 eating (2)" in names
    clip = document.animations[names.index("customer1 eating")]
    times = _accessor(document, clip.samplers[0].input)
    assert times[0] == pytest.approx(eating[0]["start"], abs=1e-5) and times[-1] == pytest.approx(eating[0]["end"],
                                                                                                   abs=1e-5)
    assert clip.extras == {"id": "customer1", "status": "eating", "start": eating[0]["start"], "end": eating[0]["end"]}
    # a clip's samples are the whole animation's, sliced
    whole = document.animations[names.index("customer1")]
    first = int(np.searchsorted(_accessor(document, whole.samplers[0].input), times[0] - 1e-6))
    part = _accessor(document, clip.samplers[5].output)
    np.testing.assert_array_equal(part, _accessor(document, whole.samplers[5].output)[first:first + len(part)])


def test_an_absent_instance_has_scale_zero_and_stays_where_it_appears(serve_food, serve_food_glb):
    snippet, _ = serve_food
    document = pygltflib.GLTF2().load(str(serve_food_glb))
    index = {n.name: i for i, n in enumerate(document.nodes)}
    channels = _channels(document, index["plate2"])
    assert channels["scale"].interpolation == "STEP"
    scale = _accessor(document, channels["scale"].output)
    present = [("plate2" in f) for f in snippet.keyframes]
    assert present[:4] == [False, False, False, True]
    assert scale[:, 0].tolist() == [1.0 if p else 0.0 for p in present]
    translation = _accessor(document, channels["translation"].output)
    np.testing.assert_allclose(translation[0], translation[3], atol=1e-7)  # no slide in from elsewhere
    assert document.nodes[index["plate2"]].scale == [0.0, 0.0, 0.0]
    assert document.nodes[index["table"]].scale == [1.0, 1.0, 1.0]


def test_meshes_have_the_spec_sizes_and_face_outwards(serve_food, serve_food_glb):
    _, spec = serve_food
    document = pygltflib.GLTF2().load(str(serve_food_glb))
    meshes = {m.name: m for m in document.meshes}
    table = meshes["table"].primitives[0]
    position = document.accessors[table.attributes.POSITION]
    # table: box 0.8 (x) by 1.2 (y), bands up to 0.75 m: in y-up x stays, height is Y, the project's y is -Z
    np.testing.assert_allclose(position.min, [-0.4, 0.0, -0.6], atol=1e-6)
    np.testing.assert_allclose(position.max, [0.4, 0.75, 0.6], atol=1e-6)
    waitress = document.accessors[meshes["waitress"].primitives[0].attributes.POSITION]
    assert math.isclose(waitress.max[1], 1.7, abs_tol=0.02) and math.isclose(waitress.min[1], 0.0, abs_tol=1e-6)
    for mesh in document.meshes:
        for primitive in mesh.primitives:
            points = _accessor(document, primitive.attributes.POSITION).astype(float)
            normals = _accessor(document, primitive.attributes.NORMAL).astype(float)
            triangles = _accessor(document, primitive.indices).reshape(-1, 3)
            a, b, c = points[triangles[:, 0]], points[triangles[:, 1]], points[triangles[:, 2]]
            face = np.cross(b - a, c - a)
            assert (np.einsum("ij,ij->i", face, normals[triangles].mean(axis=1)) > 0).all(), mesh.name


def test_same_snippet_same_bytes(serve_food):
    snippet, spec = serve_food
    assert gltf.export_glb(snippet, spec) == gltf.export_glb(snippet, spec)


def test_a_concave_polygon_footprint_triangulates_inside():
    l_shape = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float)
    triangles = gltf.triangulate(l_shape)
    assert len(triangles) == 4
    def doubled_area(a, b, c):
        (x0, y0), (x1, y1) = l_shape[b] - l_shape[a], l_shape[c] - l_shape[a]
        return x0 * y1 - x1 * y0

    assert all(doubled_area(*t) > 0 for t in triangles)  # counter-clockwise, as the caps need
    area = sum(doubled_area(*t) for t in triangles) / 2
    assert math.isclose(area, 3.0)
    for a, b, c in triangles:  # every triangle's centroid lies in the L, not in its missing corner
        cx, cy = (l_shape[a] + l_shape[b] + l_shape[c]) / 3
        assert not (cx > 1 and cy > 1)


# -- the command --------------------------------------------------------------------------------------------


def test_the_interpolated_animation_exports_with_its_samples(serve_food, tmp_path):
    """With animate()'s samples the channels carry the walks; at each keyframe's sample the pose is the keyframe's."""
    from app.animation import animate

    snippet, spec = serve_food
    animation = animate(snippet, spec)
    path = tmp_path / "dense.glb"
    atomic_write_bytes(path, gltf.export_glb(snippet, spec, animation))
    assert_valid(path)
    document = pygltflib.GLTF2().load(str(path))
    sampler = document.animations[0].samplers[0]
    np.testing.assert_allclose(_accessor(document, sampler.input), animation.times, atol=1e-5)
    np.testing.assert_allclose(document.scenes[0].extras["keyframe_times"], animation.keyframe_times)
    glb = Glb.read(path)
    times, joints = glb.joints("waitress")
    np.testing.assert_allclose(times, animation.times, atol=1e-5)
    hips = joints["hips"]
    for k, frame in enumerate(animation.keyframe_frames):
        x, y, _ = snippet.poses[k]["waitress"].position
        np.testing.assert_allclose(hips[frame, :2], [x, y], atol=1e-5)
    steps = np.linalg.norm(np.diff(hips, axis=0), axis=1)
    assert steps.max() < 0.2 and steps.sum() > 1.0  # walks in small steps, and does walk


def test_export_command_writes_a_valid_glb(serve_food, tmp_path, capsys):
    snippet, _ = serve_food
    write_snippet(snippet, tmp_path / "s.json")
    out = tmp_path / "sub" / "s.glb"
    assert main(["export", str(tmp_path / "s.json"), "-o", str(out), "--spec", "specs/restaurant.yaml"]) == 0
    assert out.read_bytes()[:4] == b"glTF"
    assert str(out) in capsys.readouterr().out
    assert_valid(out)
    document = pygltflib.GLTF2().load(str(out))
    assert document.accessors[document.animations[0].samplers[0].input].count > 10 * len(snippet.keyframes)


def test_export_keyframes_only_with_the_shipped_spec(serve_food, tmp_path):
    snippet, _ = serve_food
    write_snippet(snippet, tmp_path / "s.json")
    out = tmp_path / "k.glb"
    assert main(["export", str(tmp_path / "s.json"), "-o", str(out), "--keyframes-only"]) == 0  # no --spec
    document = pygltflib.GLTF2().load(str(out))
    times = _accessor(document, document.animations[0].samplers[0].input)
    assert times.tolist() == (np.arange(len(snippet.keyframes)) * gltf.SECONDS_PER_KEYFRAME).tolist()


@pytest.mark.parametrize("problem, expected", [
    ("no poses", "has no poses"),
    ("other venue", "venue 'restaurant'"),
    ("folder", "is a folder"),
    ("missing", "no such file"),
])
def test_bad_input_is_one_message_and_exit_2(serve_food, tmp_path, capsys, problem, expected):
    snippet, _ = serve_food
    source = tmp_path / "s.json"
    write_snippet(snippet, source)
    out, spec = tmp_path / "out.glb", "specs/restaurant.yaml"
    if problem == "no poses":
        source = ROOT / "examples" / "serve-food.json"
    elif problem == "other venue":
        spec = "specs/kitchen.yaml"
    elif problem == "folder":
        out = tmp_path
    elif problem == "missing":
        source = tmp_path / "nothing.json"
    code = main(["export", str(source), "-o", str(out), "--spec", spec])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: ") and expected in err, err
    assert "Traceback" not in err
    assert not (tmp_path / "out.glb").exists()


@pytest.mark.parametrize("problem", reference_problems(), ids=lambda p: p.name)
def test_every_reference_problem_exports_without_validator_errors(problem, tmp_path):
    snippet, spec = _posed(problem.keyframes.name, str(problem.spec), iterations=40)
    path = tmp_path / f"{problem.name}.glb"
    atomic_write_bytes(path, gltf.export_glb(snippet, spec))
    assert_valid(path)
