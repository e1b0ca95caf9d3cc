"""Shared by the tests (and benchmarks/bench_bodies.py) that read .glb files back: the Khronos validator, and an
independent reader of the skinned characters.

The reader shares no code with ``app.export``: it parses the GLB container, reads accessors by their declared
types, evaluates the animation at its sample times (the TRS of every node, static where no channel moves it),
composes the node hierarchy, and skins the meshes with the joints' world matrices and the inverse bind matrices.
Positions come back in the project's z-up frame (glTF's y-up ``(x, y, z)`` is the project's ``(x, -z, y)``).
"""

from __future__ import annotations

import json
import shutil
import struct
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
VALIDATOR = ROOT / "tests" / "js" / "validate_gltf.mjs"


def have_validator() -> bool:
    return shutil.which("node") is not None and (ROOT / "node_modules" / "gltf-validator").is_dir()


def validate(path: Path) -> dict:
    """The Khronos glTF validator's report of a file (the test is skipped where node or the validator is missing)."""
    node = shutil.which("node")
    if not have_validator():
        pytest.skip("node or node_modules/gltf-validator is missing (make install runs npm ci)")
    done = subprocess.run([node, str(VALIDATOR), str(path)], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def assert_valid(path: Path, required: bool = True) -> dict | None:
    """The validator finds 0 errors and 0 warnings (the infos and hints are shown as warnings of the test). Where
    the validator is missing the test is skipped, or (``required=False``) goes on without this check."""
    if not required and not have_validator():
        return None
    report = validate(path)
    issues = report["issues"]
    for message in issues["messages"]:
        if message["severity"] >= 2:
            warnings.warn(f"gltf-validator: {message['code']} at {message.get('pointer')}: {message['message']}",
                          stacklevel=2)
    bad = [m for m in issues["messages"] if m["severity"] <= 1]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, bad
    return report


_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def z_up(points: np.ndarray) -> np.ndarray:
    points = np.asarray(points, dtype=float)
    return np.stack([points[..., 0], -points[..., 2], points[..., 1]], axis=-1)


class Glb:
    """A .glb file's JSON and binary chunk, with its accessors as arrays."""

    def __init__(self, data: bytes):
        magic, version, length = struct.unpack_from("<4sII", data, 0)
        assert magic == b"glTF" and version == 2 and length == len(data)
        json_length, kind = struct.unpack_from("<I4s", data, 12)
        assert kind == b"JSON"
        self.json = json.loads(data[20:20 + json_length])
        offset = 20 + json_length
        bin_length, kind = struct.unpack_from("<I4s", data, offset)
        assert kind == b"BIN\0"
        self.blob = data[offset + 8:offset + 8 + bin_length]
        nodes = self.json["nodes"]
        self.parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", ())}

    @classmethod
    def read(cls, path) -> Glb:
        return cls(Path(path).read_bytes())

    def accessor(self, index: int) -> np.ndarray:
        accessor = self.json["accessors"][index]
        view = self.json["bufferViews"][accessor["bufferView"]]
        dtype = _COMPONENTS[accessor["componentType"]]
        width = _WIDTH[accessor["type"]]
        start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
        assert "byteStride" not in view, "the exporter writes tightly packed views"
        values = np.frombuffer(self.blob, dtype=dtype, count=accessor["count"] * width, offset=start)
        return values.reshape(accessor["count"], width) if width > 1 else values

    def node_index(self, name: str, **extras) -> int:
        found = [i for i, n in enumerate(self.json["nodes"]) if n.get("name") == name
                 and all(n.get("extras", {}).get(k) == v for k, v in extras.items())]
        assert len(found) == 1, (name, extras, len(found))
        return found[0]

    def animation(self, name: str | None = None) -> dict:
        """An animation by name (the first, the whole snippet, without one)."""
        animations = self.json["animations"]
        return animations[0] if name is None else next(a for a in animations if a["name"] == name)

    def sample(self, animation: dict) -> tuple[np.ndarray, dict[int, dict[str, np.ndarray]]]:
        """The animation's sample times (one input shared by its samplers) and each animated node's values there."""
        inputs = {animation["samplers"][c["sampler"]]["input"] for c in animation["channels"]}
        assert len(inputs) == 1, "the exporter samples every channel at the same times"
        times = self.accessor(inputs.pop()).astype(float)
        values: dict[int, dict[str, np.ndarray]] = {}
        for channel in animation["channels"]:
            sampler = animation["samplers"][channel["sampler"]]
            out = self.accessor(sampler["output"]).astype(float)
            assert len(out) == len(times)
            values.setdefault(channel["target"]["node"], {})[channel["target"]["path"]] = out
        return times, values

    def local_matrices(self, node: int, values: dict, count: int) -> np.ndarray:
        """(T, 4, 4) a node's local transform at each sample: its channels, else its static TRS."""
        static = self.json["nodes"][node]
        own = values.get(node, {})
        t = own.get("translation", np.tile(static.get("translation", [0.0, 0.0, 0.0]), (count, 1)))
        r = own.get("rotation", np.tile(static.get("rotation", [0.0, 0.0, 0.0, 1.0]), (count, 1)))
        s = own.get("scale", np.tile(static.get("scale", [1.0, 1.0, 1.0]), (count, 1)))
        r = r / np.linalg.norm(r, axis=1, keepdims=True)
        x, y, z, w = r.T
        m = np.zeros((count, 4, 4))
        m[:, 0, 0], m[:, 0, 1], m[:, 0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
        m[:, 1, 0], m[:, 1, 1], m[:, 1, 2] = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
        m[:, 2, 0], m[:, 2, 1], m[:, 2, 2] = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
        m[:, :3, :3] *= s[:, None, :]
        m[:, :3, 3] = t
        m[:, 3, 3] = 1.0
        return m

    def world_matrices(self, node: int, values: dict, count: int, cache: dict) -> np.ndarray:
        if node not in cache:
            local = self.local_matrices(node, values, count)
            parent = self.parent.get(node)
            cache[node] = local if parent is None else self.world_matrices(parent, values, count, cache) @ local
        return cache[node]

    def characters(self) -> list[str]:
        """The ids of the skinned characters (one skin each)."""
        return [skin["name"] for skin in self.json.get("skins", [])]

    def skeleton(self, character: str, animation: dict | None = None):
        """A character's joints over an animation (the whole snippet's by default): the sample times, the bone
        names, (T, J, 3) their world positions and (T, J, 4, 4) their world matrices, y-up as in the file."""
        skin = next(s for s in self.json["skins"] if s["name"] == character)
        times, values = self.sample(animation or self.animation())
        cache: dict = {}
        matrices = np.stack([self.world_matrices(j, values, len(times), cache) for j in skin["joints"]], axis=1)
        names = [self.json["nodes"][j]["name"] for j in skin["joints"]]
        return times, names, matrices[..., :3, 3], matrices

    def joints(self, character: str, animation: dict | None = None):
        """The sample times and each bone's world position (T, J, 3), z-up, by bone name."""
        times, names, positions, _ = self.skeleton(character, animation)
        positions = z_up(positions)
        return times, {name: positions[:, j] for j, name in enumerate(names)}

    def skinned_vertices(self, character: str, frames: np.ndarray, animation: dict | None = None) -> np.ndarray:
        """(F, V, 3) the character's mesh skinned at the sample indices ``frames``, z-up (linear blend skinning)."""
        skin_index = next(i for i, s in enumerate(self.json["skins"]) if s["name"] == character)
        skin = self.json["skins"][skin_index]
        node = next(n for n in self.json["nodes"] if n.get("skin") == skin_index)
        primitive = self.json["meshes"][node["mesh"]]["primitives"][0]
        positions = self.accessor(primitive["attributes"]["POSITION"]).astype(float)
        joints = self.accessor(primitive["attributes"]["JOINTS_0"]).astype(int)
        weights = self.accessor(primitive["attributes"]["WEIGHTS_0"]).astype(float)
        inverse = self.accessor(skin["inverseBindMatrices"]).astype(float).reshape(-1, 4, 4).transpose(0, 2, 1)
        _, _, _, matrices = self.skeleton(character, animation)
        homogeneous = np.concatenate([positions, np.ones((len(positions), 1))], axis=1)
        out = []
        for f in np.asarray(frames, dtype=int):
            joint = matrices[f] @ inverse  # (J, 4, 4)
            blended = np.einsum("vk,vkij->vij", weights, joint[joints])
            out.append(np.einsum("vij,vj->vi", blended, homogeneous)[:, :3])
        return z_up(np.array(out))

    def node_track(self, name: str, animation: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
        """A (root) node's translation at each sample of the animation, z-up."""
        index = self.node_index(name)
        times, values = self.sample(animation or self.animation())
        return times, z_up(self.world_matrices(index, values, len(times), {})[:, :3, 3])
