"""USD export (app/export/usd.py): usd-core's own validators (usdchecker's) find nothing on the stage, usd-core's
UsdSkel places every joint where the motion's forward kinematics has it (within 1 mm) and skins the body with it,
the objects move as their tracks do, the stage says z-up, metres and the snippet's time range, and the same
snippet gives the same bytes."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pxr = pytest.importorskip("pxr", reason="usd-core is not installed: make install")
from pxr import Usd, UsdGeom, UsdSkel  # noqa: E402

from app.animation import animate  # noqa: E402
from app.export import gltf, usd  # noqa: E402
from dsl.spec import load_spec  # noqa: E402
from snippet.io import read_snippet  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bvh import RIG, _quat, _world_joints  # noqa: E402  (the hand-made rig and its forward kinematics)

ROOT = Path(__file__).resolve().parent.parent
POSED = ROOT / "tests" / "data" / "serve-food-posed.json"


@pytest.fixture(scope="module")
def serve_food():
    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    snippet = read_snippet(POSED)
    return snippet, spec, animate(snippet, spec)


def _hand_made(animation):
    """Every character of the animation on the hand-made rig of tests/test_bvh.py: the hips at its place, turned by
    its yaw, the spine bending and the knee bending over time; a body box weighted to the hips and the spine."""
    motions = {}
    for node_id, track in animation.tracks.items():
        if track.kind != "character":
            continue
        n = len(animation.times)
        rotations = np.tile([0.0, 0, 0, 1], (n, len(RIG.bones), 1))
        rotations[:, 0] = [_quat((0, 0, 1), math.degrees(y)) for y in track.yaw]
        rotations[:, 1] = [_quat((0, 1, 0), 20 * math.sin(t)) for t in animation.times]
        rotations[:, 4] = [_quat((0, 1, 0), 30 + 30 * math.sin(t)) for t in animation.times]
        motions[node_id] = SimpleNamespace(
            id=node_id, rig=SimpleNamespace(category=track.category, bones=RIG.bones, parents=RIG.parents,
                                            offsets=RIG.offsets),
            times=animation.times, root=track.positions + [0, 0, 0.9], rotations=rotations,
            visible=np.asarray(track.visible), statuses=(("eating", 3.0, 7.0),))
    box = gltf.box((0.3, 0.3, 1.0), (0.0, 0.0, 1.2))
    v = len(box.positions)
    lower = box.positions[:, 2] < 1.0
    joints = np.zeros((v, 4), dtype=int)
    joints[~lower, 0] = 1  # the upper half of the box follows the spine, the lower the hips
    weights = np.tile([1.0, 0, 0, 0], (v, 1))
    body = SimpleNamespace(positions=box.positions, normals=box.normals, indices=box.indices, joints=joints,
                           weights=weights)
    return motions, {m.rig.category: body for m in motions.values()}


@pytest.fixture(scope="module")
def stage(serve_food):
    snippet, spec, animation = serve_food
    motions, meshes = _hand_made(animation)
    return usd.build_stage(snippet, spec, animation, motions, meshes), motions


def test_the_compliance_checker_finds_nothing(stage):
    assert usd.check_stage(stage[0]) == []


def test_the_checker_would_say_so(serve_food):
    snippet, spec, animation = serve_food
    motions, meshes = _hand_made(animation)
    broken = usd.build_stage(snippet, spec, animation, motions, meshes)
    broken.GetRootLayer().ClearDefaultPrim()
    body = broken.GetPrimAtPath("/Snippet/Characters/customer1/Body")
    body.RemoveAPI(UsdSkel.BindingAPI)  # skel primvars without the binding schema
    problems = usd.check_stage(broken)
    assert any("MissingDefaultPrim" in p for p in problems), problems
    assert any("SkelBindingAPI" in p or "BindingAPI" in p for p in problems), problems


def test_stage_metadata(stage, serve_food):
    stage, _ = stage
    _, _, animation = serve_food
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == animation.fps == 20
    assert stage.GetStartTimeCode() == 0 and stage.GetEndTimeCode() == len(animation.times) - 1
    assert stage.GetDefaultPrim().GetPath() == "/Snippet"
    characters = [p for p in stage.Traverse() if p.IsA(UsdSkel.Root)]
    assert sorted(p.GetCustomDataByKey("id") for p in characters) == ["customer1", "customer2", "waitress"]


def test_usd_skel_places_every_joint_where_the_motion_has_it(stage):
    stage, motions = stage
    for node_id, motion in motions.items():
        expected = _world_joints(motion)
        skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath(f"/Snippet/Characters/{node_id}/Skeleton"))
        cache = UsdSkel.Cache()
        cache.Populate(UsdSkel.Root(stage.GetPrimAtPath(f"/Snippet/Characters/{node_id}")),
                       Usd.PrimDefaultPredicate)
        query = cache.GetSkelQuery(skeleton)
        for i in (0, 137, len(motion.times) - 1):
            xforms = query.ComputeJointWorldTransforms(UsdGeom.XformCache(float(i)))
            got = np.array([m.ExtractTranslation() for m in xforms])
            error = np.linalg.norm(got - expected[i], axis=1).max()
            assert error < 1e-3, (node_id, i, error)


def test_the_body_is_bound_and_skinned_by_the_skeleton(stage):
    stage, motions = stage
    prim = stage.GetPrimAtPath("/Snippet/Characters/customer1/Body")
    binding = UsdSkel.BindingAPI(prim)
    assert prim.HasAPI(UsdSkel.BindingAPI)
    assert binding.GetSkeletonRel().GetTargets() == ["/Snippet/Characters/customer1/Skeleton"]
    assert binding.GetJointIndicesPrimvar().GetElementSize() == 4
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/Snippet/Characters/customer1"))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    skinning = cache.GetSkinningQuery(prim)
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Snippet/Characters/customer1/Skeleton")))
    rest = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get())
    motion = motions["customer1"]
    i = 300
    points = UsdGeom.Mesh(prim).GetPointsAttr().Get()
    assert skinning.ComputeSkinnedPoints(query.ComputeSkinningTransforms(float(i)), points, float(i))
    skinned = np.array(points)
    # a vertex of the lower half moves as the hips do: turned by the body's yaw about the hips and carried there
    lower = rest[:, 2] < 1.0
    hips_rest = RIG.offsets[0]
    yaw = 2 * math.atan2(motion.rotations[i, 0, 2], motion.rotations[i, 0, 3])
    turn = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
    expected = (rest[lower] - hips_rest) @ turn.T + motion.root[i]
    np.testing.assert_allclose(skinned[lower], expected, atol=1e-3)
    assert np.abs(skinned[~lower] - ((rest[~lower] - hips_rest) @ turn.T + motion.root[i])).max() > 0.01  # bent


def test_objects_move_as_their_tracks(stage, serve_food):
    stage, _ = stage
    _, _, animation = serve_food
    track = animation.tracks["plate1"]
    prim = stage.GetPrimAtPath("/Snippet/Objects/plate1")
    cache = UsdGeom.XformCache()
    for i in (0, 200, 400, len(animation.times) - 1):
        cache.SetTime(float(i))
        matrix = cache.GetLocalToWorldTransform(prim)
        np.testing.assert_allclose(np.array(matrix.ExtractTranslation()), track.positions[i], atol=1e-4)
    plate2 = UsdGeom.Imageable(stage.GetPrimAtPath("/Snippet/Objects/plate2"))
    visible = animation.tracks["plate2"].visible
    first = int(np.argmax(visible))
    assert plate2.ComputeVisibility(0.0) == UsdGeom.Tokens.invisible
    assert plate2.ComputeVisibility(float(first)) == UsdGeom.Tokens.inherited


def test_statuses_are_carried(stage):
    stage, _ = stage
    prim = stage.GetPrimAtPath("/Snippet/Characters/customer1")
    assert list(prim.GetCustomDataByKey("statuses")) == ["eating"]
    status = prim.GetAttribute("snippet:status")
    assert status.Get(10.0) == "" and status.Get(100.0) == "eating" and status.Get(200.0) == ""


def test_same_snippet_same_bytes(serve_food):
    snippet, spec, animation = serve_food
    motions, meshes = _hand_made(animation)
    for suffix in (".usda", ".usdc"):
        one = usd.stage_bytes(usd.build_stage(snippet, spec, animation, motions, meshes), suffix)
        two = usd.stage_bytes(usd.build_stage(snippet, spec, animation, motions, meshes), suffix)
        assert one == two and len(one) > 1000
    text = usd.stage_bytes(usd.build_stage(snippet, spec, animation, motions, meshes), ".usda").decode()
    assert text.startswith("#usda 1.0") and 'upAxis = "Z"' in text and "metersPerUnit = 1" in text


def test_a_usda_file_opens_again(tmp_path, serve_food):
    snippet, spec, animation = serve_food
    motions, meshes = _hand_made(animation)
    path = tmp_path / "s.usda"
    path.write_bytes(usd.stage_bytes(usd.build_stage(snippet, spec, animation, motions, meshes)))
    reopened = Usd.Stage.Open(str(path))
    assert usd.check_stage(reopened) == []
    assert len([p for p in reopened.Traverse() if p.IsA(UsdSkel.Animation)]) == 3


# -- the characters' own skeletons (app/export/skeleton.py) ---------------------------------------------------


@pytest.fixture(scope="module")
def real(serve_food):
    from app.export import skeleton

    snippet, spec, animation = serve_food
    motions = skeleton.motions(snippet, spec, animation)
    data = usd.export_usd(snippet, spec, animation, motions=motions)
    stage = Usd.Stage.CreateInMemory("real.usda")
    stage.GetRootLayer().ImportFromString(data.decode("utf-8"))
    return skeleton, motions, stage, data


def test_the_exported_snippet_complies(real):
    _, _, stage, _ = real
    assert usd.check_stage(stage) == []


def test_the_skeletons_joints_and_skinned_bodies(real):
    skeleton, motions, stage, _ = real
    for node_id, motion in motions.items():
        root = UsdSkel.Root(stage.GetPrimAtPath(f"/Snippet/Characters/{node_id}"))
        cache = UsdSkel.Cache()
        cache.Populate(root, Usd.PrimDefaultPredicate)
        query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath(f"/Snippet/Characters/{node_id}/Skeleton")))
        body = stage.GetPrimAtPath(f"/Snippet/Characters/{node_id}/Body")
        skinning = cache.GetSkinningQuery(body)
        matrices = skeleton.world_matrices(motion)
        joints = skeleton.world_joints(motion)
        mesh = skeleton.body_mesh(motion.rig)
        rest = usd.rest_world(np.asarray(motion.rig.offsets), motion.rig.parents)
        for i in (0, len(motion.times) // 2, len(motion.times) - 1):
            xforms = query.ComputeJointWorldTransforms(UsdGeom.XformCache(float(i)))
            got = np.array([m.ExtractTranslation() for m in xforms])
            assert np.linalg.norm(got - joints[i], axis=1).max() < 1e-3, (node_id, i)
            points = UsdGeom.Mesh(body).GetPointsAttr().Get()
            assert skinning.ComputeSkinnedPoints(query.ComputeSkinningTransforms(float(i)), points, float(i))
            # linear blend skinning written out here: each bone's world matrix after its rest translation undone
            blended = np.zeros_like(mesh.positions)
            for slot in range(mesh.joints.shape[1]):
                j = mesh.joints[:, slot]
                moved = (np.einsum("vab,vb->va", matrices[i, j, :3, :3], mesh.positions - rest[j])
                         + matrices[i, j, :3, 3])
                blended += mesh.weights[:, slot, None] * moved
            assert np.abs(np.array(points) - blended).max() < 2e-3, (node_id, i)


def test_the_exported_snippet_gives_the_same_bytes(real, serve_food):
    _, motions, _, data = real
    snippet, spec, animation = serve_food
    assert usd.export_usd(snippet, spec, animation, motions=motions) == data
