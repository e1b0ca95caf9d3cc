"""glTF 2.0 binary (``.glb``) export of an instantiated snippet, for Blender, Unity or any engine.

One scene: a floor the size of the spec's room (the polygon of its outline, where it has one), one node per
furniture and item whose mesh is built from the spec's geometry (each height band extruded from its footprint:
boxes, cylinders, prisms), and per character a skinned body: an armature node (the character's id, its statuses
in ``extras``) holding the joints of :mod:`app.export.skeleton` (VRM / Unity humanoid bone names), and a scene-root
mesh node skinned to them (``skins``, ``JOINTS_0`` / ``WEIGHTS_0``, inverse bind matrices). The joints carry the
postures (standing, walking with planted feet, sitting on the seat, lying, holding, the statuses' arm cycles), the
head the solved head yaw (section 4.2, θ_ch). An instance absent from the keyframes has scale 0 (STEP; a
character's on its hips joint).

Animations: the first moves everything over the whole snippet (an importer that plays, or takes its frame range
from, one animation shows all of it); then one per character and one per status span; the scene's ``extras``
give the time range and the keyframe times.

The project's frame is z-up (positions ``(x, y, z)``, yaw about +z, +x forward); glTF is y-up with
+z towards the viewer, so a point ``(x, y, z)`` is written as ``(x, z, -y)`` — a proper rotation, so
triangle winding and handedness survive — and a yaw θ about +z becomes a rotation by θ about +Y.

The bytes are deterministic: same snippet, spec and samples, same file.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass

import numpy as np

from app.export.skeleton import BONES, body_mesh, lying_pivot, motions, reclined  # noqa: F401  (the page and the tests read them here)
from dsl.descriptions import attachments
from dsl.spec import LIE, Spec, load_spec
from snippet.errors import DataError, UserError
from snippet.io import read_snippet
from snippet.model import CharacterPose, Snippet
from snippet.resources import shipped_spec
from snippet.state import HEAD, YAW, X, Y, Z, pose_row

SECONDS_PER_KEYFRAME = 2.0
CIRCLE_SEGMENTS = 24
HEAD_SIZE = (0.2, 0.17, 0.22)  # x (forward), y, z: the head's box around the head anchor
FLOOR_THICKNESS = 0.02
# the walls are cut away at a metre (what stands in the room stays in sight from above), 10 cm thick, outside
# the room's outline; a door is a gap between two of them
WALL_HEIGHT = 1.0
WALL_THICKNESS = 0.1

# glTF enums
_FLOAT, _UNSIGNED_BYTE, _UNSIGNED_SHORT, _UNSIGNED_INT = 5126, 5121, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_TRIANGLES = 4

# base colours (linear RGBA): characters blue, furniture wood, items red as in the paper's figures
FURNITURE_COLOUR = (0.45, 0.30, 0.17, 1.0)
ITEM_COLOUR = (0.80, 0.16, 0.12, 1.0)
FLOOR_COLOUR = (0.62, 0.62, 0.60, 1.0)
WALL_COLOUR = (0.80, 0.79, 0.75, 1.0)
NOSE_COLOUR = (0.05, 0.05, 0.12, 1.0)
CHARACTER_COLOURS = ((0.10, 0.30, 0.85, 1.0), (0.15, 0.55, 0.90, 1.0), (0.25, 0.20, 0.70, 1.0),
                     (0.05, 0.45, 0.65, 1.0), (0.35, 0.45, 0.95, 1.0))

# asset.generator: the name the files have carried since the exporter was snippet.gltf, kept so that the files
# stay byte for byte the same across the move to app/
GENERATOR = "activity-snippets snippet.gltf"


# -- samples: what the animation channels carry ---------------------------------------------------------------


@dataclass(frozen=True)
class KeyframeTrack:
    """One instance's poses at the keyframes only: the fields of ``app.animation.Track`` that export reads."""

    id: str
    category: str
    kind: str  # "character" | "object"
    positions: np.ndarray  # (K, 3) world metres, z-up
    yaw: np.ndarray  # (K,) body or object yaw
    head: np.ndarray  # (K,) head yaw relative to the body
    visible: np.ndarray  # (K,) bool
    recline: np.ndarray | None = None  # (K,) 1 where a character lies in bed (as ``Track.recline``), else None


@dataclass(frozen=True)
class KeyframeSamples:
    """Samples at the keyframes themselves: ``times == keyframe_times``."""

    times: np.ndarray
    keyframe_times: np.ndarray
    tracks: dict[str, KeyframeTrack]


def keyframe_samples(snippet: Snippet, seconds_per_keyframe: float = SECONDS_PER_KEYFRAME,
                     spec: Spec | None = None) -> KeyframeSamples:
    """The keyframe poses as samples, one every ``seconds_per_keyframe`` seconds.

    An instance absent from a keyframe keeps the pose of the nearest keyframe where it is present (so
    it neither slides in from the origin nor jumps while invisible) and is marked invisible there. With the
    ``spec``, a character that a ``lie`` attachment lays on a bed in a keyframe lies there (``recline`` 1).

    Examples
    --------
    >>> from snippet.model import KeyframeDescription, ObjectPose
    >>> frames = (KeyframeDescription.build([("t", "table")]), KeyframeDescription.build([]))
    >>> s = keyframe_samples(Snippet("x", "restaurant", frames, ({"t": ObjectPose((1.0, 2.0, 0.0), 0.5)}, {})))
    >>> s.times.tolist(), s.tracks["t"].visible.tolist(), s.tracks["t"].positions[1].tolist()
    ([0.0, 2.0], [True, False], [1.0, 2.0, 0.0])
    """
    if snippet.poses is None:
        raise DataError("the snippet has no poses: instantiate it first (snippet instantiate KEYFRAMES --spec ...)")
    n = len(snippet.keyframes)
    times = np.arange(n, dtype=float) * seconds_per_keyframe
    lying = [set() for _ in range(n)]
    if spec is not None and any(t.kind == "attachment" and t.anchor == LIE for t in spec.templates):
        lying = [{link.child for link in attachments(spec, snippet.keyframes, k) if link.anchor == LIE}
                 for k in range(n)]
    tracks = {}
    for node_id in snippet.instance_ids:
        present = [k for k in range(n) if node_id in snippet.poses[k]]
        if not present:
            continue
        category = next(f.node(node_id).category for f in snippet.keyframes if node_id in f)
        first = snippet.poses[present[0]][node_id]
        kind = "character" if isinstance(first, CharacterPose) else "object"
        positions, yaw, head, visible = np.zeros((n, 3)), np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
        for k in range(n):
            nearest = min(present, key=lambda j, k=k: (abs(j - k), j))
            row = pose_row(snippet.poses[nearest][node_id])
            positions[k], yaw[k], head[k] = row[[X, Y, Z]], row[YAW], row[HEAD]
            visible[k] = nearest == k
        recline = np.array([float(node_id in lying[k]) for k in range(n)])
        tracks[node_id] = KeyframeTrack(node_id, category, kind, positions, yaw, head, visible,
                                        recline if recline.any() else None)
    return KeyframeSamples(times, times.copy(), tracks)


# -- geometry ---------------------------------------------------------------------------------------------------


def footprint_outline(footprint) -> tuple[np.ndarray, bool]:
    """The footprint as a counter-clockwise polygon (N, 2) in the owner's frame, and whether it is round.

    >>> from dsl.geometry import Footprint
    >>> outline, round_ = footprint_outline(Footprint("circle", radius=1.0, offset=(2.0, 0.0)))
    >>> len(outline), round_, round(float(outline[:, 0].max()), 6)
    (24, True, 3.0)
    """
    if footprint.shape == "circle":
        angles = np.arange(CIRCLE_SEGMENTS) * (2 * math.pi / CIRCLE_SEGMENTS)
        ring = np.stack([np.cos(angles), np.sin(angles)], axis=1) * footprint.radius
        return ring + np.asarray(footprint.offset, dtype=float), True
    return np.asarray(footprint.polygon(), dtype=float), False


def triangulate(polygon: np.ndarray) -> list[tuple[int, int, int]]:
    """Ear clipping of a simple counter-clockwise polygon: triangles of vertex indices, counter-clockwise.

    >>> triangulate(np.array([[0, 0], [2, 0], [2, 2], [1, 1], [0, 2]], dtype=float))
    [(1, 2, 3), (0, 1, 3), (0, 3, 4)]
    """
    remaining = list(range(len(polygon)))
    triangles = []

    def cross(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    while len(remaining) > 3:
        for i in range(len(remaining)):
            a, b, c = remaining[i - 1], remaining[i], remaining[(i + 1) % len(remaining)]
            pa, pb, pc = polygon[a], polygon[b], polygon[c]
            if cross(pa, pb, pc) <= 1e-12:
                continue  # a reflex or flat corner is no ear
            inside = any(cross(pa, pb, polygon[j]) >= 0 and cross(pb, pc, polygon[j]) >= 0
                         and cross(pc, pa, polygon[j]) >= 0 for j in remaining if j not in (a, b, c))
            if not inside:
                triangles.append((a, b, c))
                remaining.pop(i)
                break
        else:  # numerically degenerate leftovers: a fan keeps the mesh closed
            triangles += [(remaining[0], remaining[j], remaining[j + 1]) for j in range(1, len(remaining) - 1)]
            return triangles
    triangles.append(tuple(remaining))
    return triangles


@dataclass
class MeshPart:
    """Triangles in the project's z-up frame: positions (N, 3), normals (N, 3), indices (M,)."""

    positions: np.ndarray
    normals: np.ndarray
    indices: np.ndarray

    @staticmethod
    def merge(parts: list[MeshPart]) -> MeshPart:
        offsets = np.cumsum([0] + [len(p.positions) for p in parts])
        return MeshPart(np.concatenate([p.positions for p in parts]), np.concatenate([p.normals for p in parts]),
                        np.concatenate([p.indices + o for p, o in zip(parts, offsets, strict=False)]))


def prism(outline: np.ndarray, low: float, high: float, smooth: bool = False) -> MeshPart:
    """A closed prism: ``outline`` (counter-clockwise) extruded from height ``low`` to ``high``.

    ``smooth`` gives the sides radial normals (a cylinder); otherwise each side is flat.

    >>> part = prism(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float), 0.0, 2.0)
    >>> len(part.positions), len(part.indices) // 3
    (24, 12)
    """
    n = len(outline)
    positions, normals, indices = [], [], []

    def add(vertices, normal_list, triangles):
        base = sum(len(p) for p in positions)
        positions.append(np.asarray(vertices, dtype=float))
        normals.append(np.asarray(normal_list, dtype=float))
        indices.append(np.asarray(triangles, dtype=np.int64).reshape(-1) + base)

    caps = triangulate(outline)
    add([(x, y, high) for x, y in outline], [(0, 0, 1)] * n, caps)
    add([(x, y, low) for x, y in outline], [(0, 0, -1)] * n, [(a, c, b) for a, b, c in caps])
    centre = outline.mean(axis=0)
    for i in range(n):
        a, b = outline[i], outline[(i + 1) % n]
        dx, dy = b - a
        length = math.hypot(dx, dy)
        if length < 1e-12:
            continue
        if smooth:
            ra, rb = a - centre, b - centre
            na, nb = (*(ra / np.linalg.norm(ra)), 0), (*(rb / np.linalg.norm(rb)), 0)
        else:
            na = nb = (dy / length, -dx / length, 0)  # outward: the interior is on the left of a -> b
        add([(*a, low), (*b, low), (*b, high), (*a, high)], [na, nb, nb, na], [(0, 1, 2), (0, 2, 3)])
    return MeshPart(np.concatenate(positions), np.concatenate(normals), np.concatenate(indices))


def box(size: tuple[float, float, float], centre: tuple[float, float, float]) -> MeshPart:
    """An axis-aligned box of ``size`` around ``centre`` (z-up)."""
    hx, hy, hz = (s / 2 for s in size)
    cx, cy, cz = centre
    outline = np.array([[cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy], [cx - hx, cy - hy]])
    return prism(outline, cz - hz, cz + hz)


def category_parts(category) -> MeshPart:
    """Every height band of a category, each its footprint extruded between the band's heights."""
    parts = []
    for band in category.bands:
        outline, smooth = footprint_outline(band.footprint)
        parts.append(prism(outline, band.low, band.high, smooth))
    return MeshPart.merge(parts)


def head_parts(category) -> tuple[MeshPart, MeshPart]:
    """A character's head around its head anchor (the head node's origin) and a nose showing where it looks."""
    head = box(HEAD_SIZE, (0.0, 0.0, 0.0))
    nose = box((0.06, 0.05, 0.05), (HEAD_SIZE[0] / 2 + 0.02, 0.0, -0.02))
    return head, nose


def wall_outlines(spec) -> list[np.ndarray]:
    """The footprint of each wall piece (counter-clockwise, z-up): ``WALL_THICKNESS`` outside its segment.

    >>> from dsl.spec import load_spec
    >>> [o.round(2).tolist() for o in wall_outlines(load_spec("specs/kitchen.yaml"))][-1]   # east of the door
    [[0.45, -2.1], [0.45, -2.2], [3.0, -2.2], [3.0, -2.1]]
    """
    walls = spec.room.walls()
    out = []
    for (a, b), (nx, ny) in zip(walls.segments, walls.normals, strict=True):
        a, b = np.asarray(a, float), np.asarray(b, float)
        offset = WALL_THICKNESS * np.array([nx, ny])
        out.append(np.array([a, a + offset, b + offset, b]))
    return out


def to_y_up(points: np.ndarray) -> np.ndarray:
    """``(x, y, z)`` z-up to glTF's y-up ``(x, z, -y)``.

    >>> to_y_up(np.array([[1.0, 2.0, 3.0]])).tolist()
    [[1.0, 3.0, -2.0]]
    """
    points = np.asarray(points, dtype=float)
    return np.stack([points[..., 0], points[..., 2], -points[..., 1]], axis=-1)


def yaw_quaternions(yaw: np.ndarray) -> np.ndarray:
    """Yaw about the project's +z as glTF quaternions ``(x, y, z, w)`` about +Y, each in the hemisphere of the one
    before so that linear (slerp) interpolation turns the short way.

    >>> yaw_quaternions(np.array([0.0, math.pi])).round(6).tolist()
    [[0.0, 0.0, 0.0, 1.0], [0.0, 1.0, 0.0, 0.0]]
    """
    yaw = np.asarray(yaw, dtype=float)
    quats = np.zeros((len(yaw), 4))
    quats[:, 1], quats[:, 3] = np.sin(yaw / 2), np.cos(yaw / 2)
    for i in range(1, len(quats)):
        if np.dot(quats[i], quats[i - 1]) < 0:
            quats[i] = -quats[i]
    return quats


# -- the glb writer ---------------------------------------------------------------------------------------------


class _Builder:
    """Accumulates glTF JSON and one binary buffer; every view starts on a 4-byte boundary."""

    def __init__(self):
        self.blob = bytearray()
        self.gltf: dict = {"asset": {"version": "2.0", "generator": GENERATOR},
                           "scene": 0, "scenes": [], "nodes": [], "meshes": [], "materials": [],
                           "accessors": [], "bufferViews": [], "buffers": []}
        self.material_index: dict[str, int] = {}

    def view(self, data: bytes, target: int | None = None) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.blob += data
        self.gltf["bufferViews"].append(view)
        return len(self.gltf["bufferViews"]) - 1

    def accessor(self, array: np.ndarray, kind: str, target: int | None = None, bounds: bool = False) -> int:
        if kind == "SCALAR_INDEX":
            component = _UNSIGNED_SHORT if array.max(initial=0) < 65535 else _UNSIGNED_INT
            data = array.astype(np.uint16 if component == _UNSIGNED_SHORT else np.uint32)
            kind = "SCALAR"
        else:
            component, data = _FLOAT, np.asarray(array, dtype=np.float32)
        data = np.ascontiguousarray(data)
        accessor = {"bufferView": self.view(data.tobytes(), target), "componentType": component,
                    "count": int(len(data)), "type": kind}
        if bounds:
            flat = data.reshape(len(data), -1)
            accessor["min"] = [float(x) for x in flat.min(axis=0)]
            accessor["max"] = [float(x) for x in flat.max(axis=0)]
        self.gltf["accessors"].append(accessor)
        return len(self.gltf["accessors"]) - 1

    def typed(self, array: np.ndarray, kind: str, component: int, target: int | None = None) -> int:
        """An accessor of integers (``JOINTS_0``: unsigned bytes or shorts) or matrices (``MAT4``, column-major)."""
        dtype = {_UNSIGNED_BYTE: np.uint8, _UNSIGNED_SHORT: np.uint16, _FLOAT: np.float32}[component]
        data = np.ascontiguousarray(np.asarray(array).astype(dtype))
        accessor = {"bufferView": self.view(data.tobytes(), target), "componentType": component,
                    "count": int(len(data)), "type": kind}
        self.gltf["accessors"].append(accessor)
        return len(self.gltf["accessors"]) - 1

    def animation_input(self, times: np.ndarray) -> tuple[int, int]:
        """The sample times' view and accessor (with their bounds, as the format wants of inputs)."""
        index = self.accessor(times, "SCALAR", bounds=True)
        return self.gltf["accessors"][index]["bufferView"], index

    def animation_output(self, values: np.ndarray, kind: str) -> tuple[int, int]:
        index = self.accessor(values, kind)
        return self.gltf["accessors"][index]["bufferView"], index

    def slice(self, view: int, values, kind: str, offset: int, count: int | None = None, bounds: bool = False) -> int:
        """An accessor over part of an existing view (``offset`` bytes in): a span's samples without a copy."""
        accessor = {"bufferView": view, "byteOffset": int(offset), "componentType": _FLOAT,
                    "count": int(count if count is not None else len(values)), "type": kind}
        if bounds:
            data = np.asarray(values, dtype=np.float32).reshape(len(values), -1)
            accessor["min"] = [float(x) for x in data.min(axis=0)]
            accessor["max"] = [float(x) for x in data.max(axis=0)]
        self.gltf["accessors"].append(accessor)
        return len(self.gltf["accessors"]) - 1

    def skinned_mesh(self, name: str, mesh, material: int) -> int:
        """A mesh whose vertices follow up to four joints each (a :class:`~app.export.skeleton.SkinnedMesh`)."""
        position = self.accessor(to_y_up(mesh.positions), "VEC3", _ARRAY_BUFFER, bounds=True)
        normal = self.accessor(to_y_up(mesh.normals), "VEC3", _ARRAY_BUFFER)
        joints = self.typed(mesh.joints, "VEC4", _UNSIGNED_BYTE if mesh.joints.max() < 256 else _UNSIGNED_SHORT,
                            _ARRAY_BUFFER)
        weights = self.accessor(mesh.weights, "VEC4", _ARRAY_BUFFER)
        indices = self.accessor(mesh.indices, "SCALAR_INDEX", _ELEMENT_ARRAY_BUFFER)
        self.gltf["meshes"].append({"name": name, "primitives": [{
            "attributes": {"POSITION": position, "NORMAL": normal, "JOINTS_0": joints, "WEIGHTS_0": weights},
            "indices": indices, "material": material, "mode": _TRIANGLES}]})
        return len(self.gltf["meshes"]) - 1

    def skin(self, name: str, joints: list[int], inverse_bind: np.ndarray) -> int:
        matrices = self.typed(np.transpose(inverse_bind, (0, 2, 1)).reshape(len(joints), 16), "MAT4", _FLOAT)
        self.gltf.setdefault("skins", []).append({"name": name, "joints": joints, "skeleton": joints[0],
                                                  "inverseBindMatrices": matrices})
        return len(self.gltf["skins"]) - 1

    def material(self, name: str, colour) -> int:
        if name not in self.material_index:
            self.gltf["materials"].append({"name": name, "pbrMetallicRoughness": {
                "baseColorFactor": [float(c) for c in colour], "metallicFactor": 0.0, "roughnessFactor": 0.85}})
            self.material_index[name] = len(self.gltf["materials"]) - 1
        return self.material_index[name]

    def mesh(self, name: str, parts: list[tuple[MeshPart, int]]) -> int:
        primitives = []
        for part, material in parts:
            position = self.accessor(to_y_up(part.positions), "VEC3", _ARRAY_BUFFER, bounds=True)
            normal = self.accessor(to_y_up(part.normals), "VEC3", _ARRAY_BUFFER)
            indices = self.accessor(part.indices, "SCALAR_INDEX", _ELEMENT_ARRAY_BUFFER)
            primitives.append({"attributes": {"POSITION": position, "NORMAL": normal}, "indices": indices,
                               "material": material, "mode": _TRIANGLES})
        self.gltf["meshes"].append({"name": name, "primitives": primitives})
        return len(self.gltf["meshes"]) - 1

    def node(self, node: dict) -> int:
        self.gltf["nodes"].append(node)
        return len(self.gltf["nodes"]) - 1

    def glb(self) -> bytes:
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.gltf["buffers"] = [{"byteLength": len(self.blob)}]
        text = json.dumps(self.gltf, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode("utf-8")
        text += b" " * (-len(text) % 4)
        total = 12 + 8 + len(text) + 8 + len(self.blob)
        return b"".join([struct.pack("<4sII", b"glTF", 2, total),
                         struct.pack("<I4s", len(text), b"JSON"), text,
                         struct.pack("<I4s", len(self.blob), b"BIN\0"), bytes(self.blob)])


def fill_hidden(values: np.ndarray, visible: np.ndarray) -> np.ndarray:
    """Samples where the instance is absent (or not finite) take the nearest good sample, so that an instance
    appears where it will be rather than sliding in from wherever it was parked.

    >>> fill_hidden(np.array([0.0, 0.0, 3.0, np.nan, 5.0]), np.array([False, False, True, True, True])).tolist()
    [3.0, 3.0, 3.0, 3.0, 5.0]
    """
    values = np.array(values, dtype=float)
    good = np.asarray(visible, dtype=bool) & np.isfinite(values).reshape(len(values), -1).all(axis=1)
    if good.all() or not good.any():
        return np.nan_to_num(values)
    bad = np.flatnonzero(~good)
    values[bad] = values[nearest_of(np.flatnonzero(good), bad)]
    return values


def nearest_of(present: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """For each of ``rows``, the nearest of the sorted sample indices ``present`` (of two as near, the earlier):
    ``present[np.abs(present[None, :] - rows[:, None]).argmin(axis=1)]`` without its rows × present matrix.

    >>> nearest_of(np.array([2, 3, 7]), np.array([0, 1, 4, 5, 6, 9])).tolist()
    [2, 2, 3, 3, 7, 7]
    """
    present, rows = np.asarray(present), np.asarray(rows)
    after = np.clip(np.searchsorted(present, rows), 0, len(present) - 1)
    before = np.maximum(after - 1, 0)
    take_before = np.abs(rows - present[before]) <= np.abs(present[after] - rows)
    return present[np.where(take_before, before, after)]


def to_y_up_quaternions(quats: np.ndarray) -> np.ndarray:
    """Rotations of the project's z-up frame ``(x, y, z, w)`` as glTF's y-up ones: the axis turns as a point does.

    >>> to_y_up_quaternions(np.array([[0.0, 0.0, math.sin(0.5), math.cos(0.5)]])).round(6).tolist()   # about +z
    [[0.0, 0.479426, -0.0, 0.877583]]
    """
    q = np.asarray(quats, dtype=float)
    return np.stack([q[..., 0], q[..., 2], -q[..., 1], q[..., 3]], axis=-1)


def export_glb(snippet: Snippet, spec, samples=None, *, bodies: dict | None = None) -> bytes:
    """The snippet as glTF 2.0 binary bytes.

    Characters are skinned meshes: a node per character (its armature, with its statuses in ``extras``) holding
    the joints of :mod:`app.export.skeleton` (VRM humanoid bone names), and a scene-root mesh node skinned to them
    (4 weights per vertex, inverse bind matrices). Furniture and items are a node each with its mesh.

    Animations: the first, named by the snippet's label, moves everything over the whole snippet (an importer that
    plays one animation, or sets its frame range from one, as Blender does, shows all of it); then one per
    character (its joints alone) and one per status span of a character (``"<id> <status>"``, over the span's
    time, ``extras`` saying which). The three share their samples: the spans' accessors are slices of the
    character's. The scene's ``extras`` hold the time range (``start``, ``end`` seconds, ``fps``) and the
    keyframe times.

    Parameters
    ----------
    snippet:
        An instantiated snippet (with poses).
    spec:
        The checked venue spec (``dsl.spec.Spec``) whose categories give the meshes.
    samples:
        What the animation channels carry: anything with ``times``, ``keyframe_times`` and ``tracks`` (id ->
        track with ``positions``, ``yaw``, ``head``, ``visible``), such as ``app.animation.animate``'s
        result; default: the keyframe poses alone (:func:`keyframe_samples`).
    bodies:
        The characters' :func:`app.export.skeleton.motions` of ``samples`` where they are already posed (the page's,
        :func:`app.export.viewer.render_html`); made here when not given.
    """
    if snippet.venue != spec.venue:
        raise UserError(f"the snippet is for venue {snippet.venue!r}, the spec ({spec.path}) for {spec.venue!r}")
    if samples is None:
        samples = keyframe_samples(snippet, spec=spec)
    unknown = sorted({t.category for t in samples.tracks.values()} - set(spec.categories))
    if unknown:
        raise UserError(f"{spec.path}: no category {unknown[0]!r} in venue {spec.venue!r} "
                        f"(it has: {', '.join(sorted(spec.categories))})")
    times = np.asarray(samples.times, dtype=float)
    if len(times) == 0 or np.any(np.diff(times) <= 0):
        raise ValueError("sample times must be non-empty and strictly increasing")

    builder = _Builder()
    character_names = sorted(name for name, c in spec.categories.items() if c.is_character)
    if bodies is None:
        bodies = motions(snippet, spec, samples)
    meshes: dict[str, int] = {}
    for track in samples.tracks.values():
        if track.category in meshes:
            continue
        category = spec.categories[track.category]
        if category.is_character:
            colour = CHARACTER_COLOURS[character_names.index(track.category) % len(CHARACTER_COLOURS)]
            rig = next(m.rig for m in bodies.values() if m.rig.category == track.category)
            meshes[track.category] = builder.skinned_mesh(track.category, body_mesh(rig),
                                                          builder.material(track.category, colour))
        else:
            kind_colour = FURNITURE_COLOUR if category.kind == "furniture" else ITEM_COLOUR
            meshes[track.category] = builder.mesh(track.category, [
                (category_parts(category), builder.material(category.kind, kind_colour))])

    width, depth = spec.room_size
    slab = (prism(np.asarray(spec.room.outline(), dtype=float), -FLOOR_THICKNESS, 0.0) if spec.room.shaped
            else box((width, depth, FLOOR_THICKNESS), (0.0, 0.0, -FLOOR_THICKNESS / 2)))  # an outline's own floor
    floor = builder.mesh("floor", [(slab, builder.material("floor", FLOOR_COLOUR))])
    roots = [builder.node({"name": "floor", "mesh": floor})]
    walls = wall_outlines(spec)
    if walls:
        material = builder.material("wall", WALL_COLOUR)
        mesh = builder.mesh("walls", [(prism(outline, 0.0, WALL_HEIGHT), material) for outline in walls])
        roots.append(builder.node({"name": "walls", "mesh": mesh, "extras": {"part": "walls",
                                                                             "doors": len(spec.room.doors)}}))

    time_view, time_accessor = builder.animation_input(times)
    everything: list[tuple[int, str, int, str]] = []  # (node, path, output accessor, interpolation)
    per_character: list[tuple[str, list[tuple[int, str, int, str]]]] = []
    # name, extras, (node, path, view, bytes per sample, interpolation)
    spans: list[tuple[str, dict, list[tuple[int, str, int, int, str]]]] = []

    real = snippet.fixed_ids  # a real scene's instances (section 7.4), marked in their extras
    for node_id, track in samples.tracks.items():
        visible = np.asarray(track.visible, dtype=bool)
        scale = np.repeat(visible.astype(float)[:, None], 3, axis=1)
        extras = {"id": node_id, "category": track.category, "kind": track.kind, "real": node_id in real}
        if node_id in bodies:
            body = bodies[node_id]
            channels = []
            joints = []
            rotations = to_y_up_quaternions(body.rotations)
            for j, bone in enumerate(BONES):
                joint = {"name": bone, "extras": {"id": node_id, "bone": bone}}
                if j == 0:
                    joint["translation"] = [float(np.float32(x)) for x in to_y_up(body.root[:1])[0]]
                    joint["scale"] = [float(x) for x in scale[0]]
                else:
                    joint["translation"] = [float(np.float32(x)) for x in to_y_up(body.rig.offsets[j:j + 1])[0]]
                joint["rotation"] = [float(np.float32(x)) for x in rotations[0, j]]
                joints.append(builder.node(joint))
            for j, p in enumerate(body.rig.parents):
                if p >= 0:
                    builder.gltf["nodes"][joints[p]].setdefault("children", []).append(joints[j])
            extras["statuses"] = [{"status": name, "start": round(start, 6), "end": round(end, 6)}
                                  for name, start, end in body.statuses]
            extras["skeleton"] = "VRM 1.0 humanoid bone names"
            armature = builder.node({"name": node_id, "children": [joints[0]], "extras": extras})
            roots.append(armature)
            rest = body.rig.rest
            inverse = np.tile(np.eye(4), (len(BONES), 1, 1))
            inverse[:, :3, 3] = -to_y_up(rest)
            skin = builder.skin(node_id, joints, inverse)
            roots.append(builder.node({"name": f"{node_id} body", "mesh": meshes[track.category], "skin": skin,
                                       "extras": {"id": node_id, "part": "body"}}))
            outputs = [(joints[0], "translation", builder.animation_output(to_y_up(body.root), "VEC3"), "LINEAR"),
                       (joints[0], "scale", builder.animation_output(scale, "VEC3"), "STEP")]
            outputs += [(joints[j], "rotation", builder.animation_output(rotations[:, j], "VEC4"), "LINEAR")
                        for j in range(len(BONES))]
            channels = [(node, path, accessor, interp) for node, path, (_, accessor), interp in outputs]
            everything += channels
            per_character.append((node_id, channels))
            for name, start, end in body.statuses:
                first = int(np.searchsorted(times, start - 1e-9))
                last = int(np.searchsorted(times, end + 1e-9)) - 1
                if last <= first:
                    continue
                taken = sum(1 for n, _, _ in spans if n.startswith(f"{node_id} {name}"))
                label = f"{node_id} {name}" + (f" ({taken + 1})" if taken else "")
                spans.append((label, {"id": node_id, "status": name, "start": round(start, 6), "end": round(end, 6),
                                      "first": first, "last": last},
                              [(node, path, view, width, interp) for node, path, (view, _), interp, width in
                               ((node, path, out, interp, 4 * (3 if path != "rotation" else 4))
                                for node, path, out, interp in outputs)]))
            continue
        positions = to_y_up(fill_hidden(track.positions, visible))
        body_q = yaw_quaternions(fill_hidden(track.yaw, visible))
        node = {"name": node_id, "mesh": meshes[track.category],
                "translation": [float(np.float32(x)) for x in positions[0]],
                "rotation": [float(np.float32(x)) for x in body_q[0]], "scale": [float(x) for x in scale[0]],
                "extras": extras}
        index = builder.node(node)
        roots.append(index)
        everything += [(index, "translation", builder.animation_output(positions, "VEC3")[1], "LINEAR"),
                       (index, "rotation", builder.animation_output(body_q, "VEC4")[1], "LINEAR"),
                       (index, "scale", builder.animation_output(scale, "VEC3")[1], "STEP")]

    def animation(name, channels, time, extras=None):
        samplers, out = [], []
        for node, path, accessor, interp in channels:
            samplers.append({"input": time, "output": accessor, "interpolation": interp})
            out.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": path}})
        entry = {"name": name, "samplers": samplers, "channels": out}
        if extras:
            entry["extras"] = extras
        return entry

    animations = [animation(snippet.label, everything, time_accessor, {"whole": True})]
    animations += [animation(node_id, channels, time_accessor, {"id": node_id}) for node_id, channels in per_character]
    for name, extras, channels in spans:
        first, last = extras.pop("first"), extras.pop("last")
        span_time = builder.slice(time_view, times[first:last + 1], "SCALAR", 4 * first, bounds=True)
        sliced = [(node, path, builder.slice(view, None, "VEC3" if width == 12 else "VEC4", width * first,
                                             count=last - first + 1), interp)
                  for node, path, view, width, interp in channels]
        animations.append(animation(name, sliced, span_time, extras))
    duration = float(times[-1])
    fps = (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 else 0.0
    builder.gltf["scenes"].append({"name": snippet.label, "nodes": roots, "extras": {
        "label": snippet.label, "venue": snippet.venue, "source": snippet.source,
        "keyframe_times": [float(t) for t in np.asarray(samples.keyframe_times, dtype=float)],
        "start": float(times[0]), "end": duration, "fps": round(float(fps), 6),
        "frame": "y-up; the project's (x, y, z) z-up is written (x, z, -y)"}})
    builder.gltf["animations"] = animations
    return builder.glb()


# -- the command ------------------------------------------------------------------------------------------------


def load_posed(snippet_path: str, spec_path: str | None):
    """The instantiated snippet of ``snippet_path`` and its spec: ``spec_path`` or the shipped spec of its venue."""
    snippet = read_snippet(snippet_path)
    if snippet.poses is None:
        raise DataError(f"{snippet_path}: the snippet has no poses: instantiate it first "
                        f"(snippet instantiate {snippet_path} --spec SPEC -o POSED.json)")
    if spec_path is None:
        spec_path = shipped_spec(snippet.venue)
    spec = load_spec(spec_path)
    if snippet.venue != spec.venue:
        raise UserError(f"{snippet_path}: $.venue: the snippet is for venue {snippet.venue!r}, the spec "
                        f"{spec_path} is for {spec.venue!r}")
    check_within_reach(snippet, spec, snippet_path)
    return snippet, spec


def check_within_reach(snippet: Snippet, spec: Spec, name: str) -> None:
    """Every pose lies within the room grown by its own size on every side (and 0 to 100 m up): a posed
    instance kilometres away is a broken file, and drawing or animating it would take unbounded memory."""
    half = np.asarray(spec.room_size[:2], dtype=float) * 1.5
    x0, y0, x1, y1 = spec.room.bounds
    centre = ((x0 + x1) / 2, (y0 + y1) / 2)  # the origin, but for an outline not centred on it
    for k, frame in enumerate(snippet.poses or ()):
        for node_id, pose in frame.items():
            x, y, z = pose.position
            if abs(x - centre[0]) > half[0] or abs(y - centre[1]) > half[1] or not -1.0 <= z <= 100.0:
                raise DataError(f"{name}: $.poses[{k}].{node_id}.position: ({x:g}, {y:g}, {z:g}) lies far outside "
                                f"the {spec.room_size[0]:g} x {spec.room_size[1]:g} m room of the {spec.venue} "
                                f"(at most {half[0]:g}, {half[1]:g} m from its centre)")
