"""Universal Scene Description export (``usd-core``): the snippet for Omniverse, Isaac Sim, Houdini or Blender.

One stage, **z-up** (``upAxis = "Z"``, the project's own frame: x forward, y left, z up, no axis is turned) and in
**metres** (``metersPerUnit = 1``); one time code per animation sample (``timeCodesPerSecond`` = the animation's
rate, 20 by default), ``startTimeCode`` 0 and ``endTimeCode`` the last sample, so a player shows the whole
snippet. The root prim ``/Snippet`` (the ``defaultPrim``) holds:

* ``Floor`` and ``Walls``: meshes (the glTF export's).
* ``Characters/<id>``: a ``SkelRoot`` per character, holding a ``Skeleton`` (the rig of
  :mod:`app.export.skeleton`: joints named by path, ``hips/spine/chest/...``, bind and rest transforms), a
  ``SkelAnimation`` ``Motion`` (per sample: every joint's local translation and rotation, the hips' carrying the
  character's place and body turn) bound as the skeleton's ``skel:animationSource``, and the body mesh
  (:func:`app.export.skeleton.body_mesh`) bound to the skeleton with ``UsdSkelBindingAPI`` (four joint indices
  and weights per vertex). The SkelRoot's ``visibility`` is ``invisible`` while the character is absent; its
  status spans are in ``customData`` (``statuses``: name, start and end in seconds) and, per time, in the
  ``snippet:status`` attribute.
* ``Objects/<id>``: an ``Xform`` per furniture or item (``xformOp:translate``, ``xformOp:rotateZ`` in degrees,
  time-sampled where they move, and ``visibility``) over its mesh.

Prim names are the ids made valid USD identifiers (``waiter-1`` is ``waiter_1``); each prim's ``customData``
keeps the id itself. Meshes carry ``displayColor`` in the glTF export's colours and ``subdivisionScheme = "none"``
(they are low-poly as they are; a renderer must not smooth them).

The file is ``.usda`` (text) where the name asks for it, ``snippet run``'s ``snippet.usda``: the same snippet
gives the same bytes (numbers rounded to :data:`DIGITS` decimals before they are written). ``.usdc`` (binary
crate) or ``.usd`` is written by usd-core's crate writer; its bytes are deterministic too as far as
``tests/test_usd.py`` measures (two exports of one snippet).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from app.export import gltf, skeleton
from snippet.errors import UserError

DIGITS = 5  # decimals kept of every number written: 10 µm, 1e-5 of a quaternion
FORMATS = (".usda", ".usdc", ".usd")


def _pxr():
    try:
        from pxr import Gf, Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt
    except ImportError:
        raise UserError("USD export needs usd-core: run `make install` (or pip install usd-core)") from None
    return Gf, Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt


def _r(array) -> np.ndarray:
    return np.round(np.asarray(array, dtype=float), DIGITS) + 0.0  # + 0.0: no -0 in the text


def joint_paths(bones, parents) -> list[str]:
    """UsdSkel's joint names: each bone's path from the root bone (``hips/spine/chest``).

    >>> joint_paths(("hips", "spine", "leftUpperLeg"), (-1, 0, 0))
    ['hips', 'hips/spine', 'hips/leftUpperLeg']
    """
    paths: list[str] = []
    for bone, parent in zip(bones, parents, strict=True):
        paths.append(bone if parent < 0 else f"{paths[parent]}/{bone}")
    return paths


def rest_world(offsets: np.ndarray, parents) -> np.ndarray:
    """Each bone's rest position in the character's frame (its base point at the origin): the offsets summed
    along the chain (the rest pose turns no bone)."""
    world = np.zeros((len(parents), 3))
    for j, p in enumerate(parents):
        world[j] = offsets[j] + (world[p] if p >= 0 else 0.0)
    return world


def _translation_matrices(points: np.ndarray) -> np.ndarray:
    # USD's matrices act on row vectors: the translation is the last row
    out = np.tile(np.eye(4), (len(points), 1, 1))
    out[:, 3, :3] = points
    return out


class _Names:
    """Valid, distinct prim names for ids."""

    def __init__(self, tf):
        self.tf, self.used = tf, set()

    def __call__(self, text: str) -> str:
        base = self.tf.MakeValidIdentifier(text)
        name, n = base, 1
        while name in self.used:
            n += 1
            name = f"{base}_{n}"
        self.used.add(name)
        return name


def build_stage(snippet, spec, animation, motions: dict, meshes: dict):
    """The stage (in memory) of ``snippet`` animated by ``animation``: ``motions`` (character id ->
    :class:`~app.export.skeleton.Motion`), ``meshes`` (character category -> its
    :class:`~app.export.skeleton.SkinnedMesh`)."""
    Gf, Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt = _pxr()
    if snippet.venue != spec.venue:
        raise UserError(f"the snippet is for venue {snippet.venue!r}, the spec ({spec.path}) for {spec.venue!r}")
    times = np.asarray(animation.times, dtype=float)
    fps = float(getattr(animation, "fps", 0) or (1.0 / np.median(np.diff(times)) if len(times) > 1 else 20.0))
    codes = _r(times * fps)

    stage = Usd.Stage.CreateInMemory("snippet.usda")
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, UsdGeom.LinearUnits.meters)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(float(codes[0]))
    stage.SetEndTimeCode(float(codes[-1]))
    root = UsdGeom.Xform.Define(stage, "/Snippet")
    stage.SetDefaultPrim(root.GetPrim())
    root.GetPrim().SetCustomData({
        "label": snippet.label, "venue": snippet.venue, "source": snippet.source or "",
        "keyframeTimes": Vt.DoubleArray([float(t) for t in _r(animation.keyframe_times)]),
        "frame": "z-up, metres: the project's own (x forward, y left, z up)"})

    def mesh(path: str, positions, normals, indices, colour):
        m = UsdGeom.Mesh.Define(stage, path)
        points = _r(positions)
        m.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
        m.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(_r(normals).astype(np.float32)))
        m.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        indices = np.asarray(indices, dtype=np.int64).reshape(-1)
        m.CreateFaceVertexCountsAttr(Vt.IntArray([3] * (len(indices) // 3)))
        m.CreateFaceVertexIndicesAttr(Vt.IntArray([int(i) for i in indices]))
        m.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        m.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, points.min(axis=0))),
                                          Gf.Vec3f(*map(float, points.max(axis=0)))]))
        m.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, colour[:3]))]))
        return m

    width, depth = spec.room_size
    slab = (gltf.prism(np.asarray(spec.room.outline(), dtype=float), -gltf.FLOOR_THICKNESS, 0.0) if spec.room.shaped
            else gltf.box((width, depth, gltf.FLOOR_THICKNESS), (0.0, 0.0, -gltf.FLOOR_THICKNESS / 2)))
    mesh("/Snippet/Floor", slab.positions, slab.normals, slab.indices, gltf.FLOOR_COLOUR)
    walls = gltf.wall_outlines(spec)
    if walls:
        part = gltf.MeshPart.merge([gltf.prism(outline, 0.0, gltf.WALL_HEIGHT) for outline in walls])
        mesh("/Snippet/Walls", part.positions, part.normals, part.indices, gltf.WALL_COLOUR)

    UsdGeom.Scope.Define(stage, "/Snippet/Characters")
    UsdGeom.Scope.Define(stage, "/Snippet/Objects")
    names = _Names(Tf)
    character_names = sorted(name for name, c in spec.categories.items() if c.is_character)

    def visibility(imageable, visible: np.ndarray):
        attribute = imageable.CreateVisibilityAttr()
        if visible.all():
            return
        for i, seen in enumerate(visible):
            if i == 0 or seen != visible[i - 1]:
                attribute.Set(UsdGeom.Tokens.inherited if seen else UsdGeom.Tokens.invisible, float(codes[i]))

    for node_id, track in animation.tracks.items():
        if track.category not in spec.categories:
            raise UserError(f"{spec.path}: no category {track.category!r} in venue {spec.venue!r}")
        category = spec.categories[track.category]
        visible = np.asarray(track.visible, dtype=bool)
        if category.is_character and node_id in motions:
            motion = motions[node_id]
            _character(stage, f"/Snippet/Characters/{names(node_id)}", node_id, motion, meshes[track.category],
                       gltf.CHARACTER_COLOURS[character_names.index(track.category) % len(gltf.CHARACTER_COLOURS)],
                       codes, mesh, visibility)
            continue
        path = f"/Snippet/Objects/{names(node_id)}"
        xform = UsdGeom.Xform.Define(stage, path)
        xform.GetPrim().SetCustomData({"id": node_id, "category": track.category, "kind": track.kind,
                                       "real": node_id in snippet.fixed_ids})
        positions = _r(gltf.fill_hidden(track.positions, visible))
        yaw = _r(np.rad2deg(np.unwrap(gltf.fill_hidden(track.yaw, visible))))
        translate = xform.AddTranslateOp()
        rotate = xform.AddRotateZOp()
        if np.ptp(positions, axis=0).max() == 0:
            translate.Set(Gf.Vec3d(*map(float, positions[0])))
        else:
            for i, p in enumerate(positions):
                translate.Set(Gf.Vec3d(*map(float, p)), float(codes[i]))
        if np.ptp(yaw) == 0:
            rotate.Set(float(yaw[0]))
        else:
            for i, angle in enumerate(yaw):
                rotate.Set(float(angle), float(codes[i]))
        visibility(xform, visible)
        part = gltf.category_parts(category)
        mesh(f"{path}/Geometry", part.positions, part.normals, part.indices,
             gltf.FURNITURE_COLOUR if category.kind == "furniture" else gltf.ITEM_COLOUR)
    return stage


def _character(stage, path: str, node_id: str, motion, body, colour, codes, mesh, visibility) -> None:
    Gf, Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt = _pxr()
    rig = motion.rig
    parents = [int(p) for p in rig.parents]
    joints = Vt.TokenArray(joint_paths(rig.bones, parents))
    offsets = np.asarray(rig.offsets, dtype=float)
    skel_root = UsdSkel.Root.Define(stage, path)
    statuses = [(str(name), float(start), float(end)) for name, start, end in motion.statuses]
    skel_root.GetPrim().SetCustomData({
        "id": node_id, "category": rig.category, "kind": "character",
        "statuses": Vt.StringArray([name for name, _, _ in statuses]),
        "statusStarts": Vt.DoubleArray([round(start, DIGITS) for _, start, _ in statuses]),
        "statusEnds": Vt.DoubleArray([round(end, DIGITS) for _, _, end in statuses])})
    visible = np.asarray(motion.visible, dtype=bool)
    visibility(skel_root, visible)
    status = skel_root.GetPrim().CreateAttribute("snippet:status", Sdf.ValueTypeNames.String, custom=True)
    times = np.asarray(motion.times, dtype=float)
    status.Set("", float(codes[0]))  # held samples: before the first span, none
    for name, start, end in statuses:
        status.Set(name, float(codes[min(np.searchsorted(times, start - 1e-9), len(codes) - 1)]))
        after = np.searchsorted(times, end - 1e-9)
        if after < len(codes):
            status.Set("", float(codes[after]))

    skeleton = UsdSkel.Skeleton.Define(stage, f"{path}/Skeleton")
    skeleton.CreateJointsAttr(joints)
    skeleton.CreateJointNamesAttr(Vt.TokenArray(list(rig.bones)))
    rest = _r(rest_world(offsets, parents))
    skeleton.CreateBindTransformsAttr(Vt.Matrix4dArray.FromNumpy(_translation_matrices(rest)))
    local = _r(offsets)
    skeleton.CreateRestTransformsAttr(Vt.Matrix4dArray.FromNumpy(_translation_matrices(local)))

    animation = UsdSkel.Animation.Define(stage, f"{path}/Motion")
    animation.CreateJointsAttr(joints)
    animation.CreateScalesAttr(Vt.Vec3hArray.FromNumpy(np.ones((len(parents), 3), dtype=np.float16)))
    translations = animation.CreateTranslationsAttr()
    rotations = animation.CreateRotationsAttr()
    root = _r(gltf.fill_hidden(motion.root, visible))
    quats = np.asarray(motion.rotations, dtype=float)
    if not visible.all() and visible.any():  # absent: the nearest present pose, as the glTF export does
        present = np.flatnonzero(visible)
        quats = quats[present[np.abs(present[None, :] - np.arange(len(quats))[:, None]).argmin(axis=1)]]
    quats = _r(quats)
    for i, code in enumerate(codes):
        frame = local.copy()
        frame[0] = root[i]
        translations.Set(Vt.Vec3fArray.FromNumpy(frame.astype(np.float32)), float(code))
        rotations.Set(Vt.QuatfArray.FromNumpy(quats[i].astype(np.float32)), float(code))
    binding = UsdSkel.BindingAPI.Apply(skeleton.GetPrim())
    binding.CreateAnimationSourceRel().SetTargets([animation.GetPath()])

    body_mesh = mesh(f"{path}/Body", body.positions, body.normals, body.indices, colour)
    skin = UsdSkel.BindingAPI.Apply(body_mesh.GetPrim())
    skin.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
    joint_indices = np.asarray(body.joints)
    influences = joint_indices.shape[1]
    skin.CreateJointIndicesPrimvar(False, influences).Set(Vt.IntArray([int(i) for i in joint_indices.reshape(-1)]))
    weights = np.asarray(body.weights, dtype=float)
    skin.CreateJointWeightsPrimvar(False, influences).Set(
        Vt.FloatArray([float(w) for w in _r(weights).reshape(-1)]))
    skin.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))


def stage_bytes(stage, suffix: str = ".usda") -> bytes:
    """The stage's root layer as the bytes of a ``suffix`` file (:data:`FORMATS`)."""
    if suffix not in FORMATS:
        raise UserError(f"a USD file's name ends in {', '.join(FORMATS)}, not {suffix or 'nothing'!r}")
    layer = stage.GetRootLayer()
    if suffix == ".usda":
        return layer.ExportToString().encode("utf-8")
    handle, name = tempfile.mkstemp(suffix=suffix)  # the crate writer writes files only
    os.close(handle)
    try:
        if not layer.Export(name, args={"format": "usdc"}):
            raise UserError(f"usd-core could not write a {suffix} file")
        return Path(name).read_bytes()
    finally:
        os.unlink(name)


def export_usd(snippet, spec, animation, suffix: str = ".usda", motions: dict | None = None) -> bytes:
    """The snippet's stage (:func:`build_stage`, the characters' skeletons and motions from
    :mod:`app.export.skeleton`, or ``motions`` made from ``animation`` already) as the bytes of a ``suffix`` file."""
    if motions is None:
        motions = skeleton.motions(snippet, spec, animation)
    meshes = {}
    for motion in motions.values():
        if motion.rig.category not in meshes:
            meshes[motion.rig.category] = skeleton.body_mesh(motion.rig)
    return stage_bytes(build_stage(snippet, spec, animation, motions, meshes), suffix)


def check_stage(stage) -> list[str]:
    """usd-core's own validators (the ones ``usdchecker`` runs, every one registered) over ``stage``: each
    error or warning as ``type name: message``; empty when it complies."""
    from pxr import UsdValidation

    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return [f"{e.GetType().displayName if hasattr(e.GetType(), 'displayName') else e.GetType()} {e.GetName()}: "
            f"{e.GetMessage()}" for e in errors if not e.HasNoError()]
