"""Open a snippet's .glb or .usd in Blender showing the whole snippet at its own rate.

What Blender 4.5 does by itself (measured by benchmarks/blender_check.py, `make bench-blender`):

* its glTF importer keys each animation at its times x the scene's frame rate as it is (24 fps in a new scene) and
  leaves the scene's frame range at 1-250, whatever the file says: glTF has no field for a scene's range, and the
  importer reads none (the snippet's ``start``, ``end`` and ``fps`` are in the scene's ``extras``, which it imports
  as the scene's custom properties, and nothing more);
* its USD importer sets the scene's range from the stage's ``startTimeCode`` and ``endTimeCode`` (one frame per
  time code) but not its rate: the stage says ``framesPerSecond = timeCodesPerSecond = 20``, the scene stays at 24,
  so the snippet plays 1.2 times too fast.

This script sets the scene's rate from the file before it imports (so that the glTF's keys land one frame per
sample) and, after, the scene's range to the snippet's (from the glb's scene extras; from the stage's time codes for
USD), then shows its first frame. Run it in Blender, the file after ``--``:

    blender --python "$(.venv/bin/python -m app.export.blender_import)" -- out/serve-food/snippet.glb

(``python -m app.export.blender_import`` outside Blender prints this file's path.) ``--save PATH.blend`` also
saves the scene (with ``blender -b`` for no window). It needs nothing but Blender's own Python (``bpy``).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import struct
import sys
from pathlib import Path

GLTF_SUFFIXES = (".glb", ".gltf")
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def gltf_json(path: Path) -> dict:
    """The glTF JSON of a .glb (its first chunk) or a .gltf."""
    data = path.read_bytes()
    if path.suffix.lower() == ".gltf":
        return json.loads(data.decode("utf-8"))
    magic, version, _ = struct.unpack_from("<4sII", data, 0)
    if magic != b"glTF" or version != 2:
        raise ValueError(f"{path}: not a glTF 2.0 binary file")
    length, kind = struct.unpack_from("<I4s", data, 12)
    if kind != b"JSON":
        raise ValueError(f"{path}: its first chunk is not JSON")
    return json.loads(data[20:20 + length].decode("utf-8"))


def gltf_timing(document: dict) -> tuple[float, float, float]:
    """(start s, end s, samples per second) of a snippet's glTF: its scene's extras, else the animations' inputs
    (at 24 fps, Blender's default, where the file states no rate)."""
    scenes = document.get("scenes") or [{}]
    extras = scenes[document.get("scene", 0)].get("extras") or {}
    if {"start", "end", "fps"} <= set(extras) and float(extras["fps"]) > 0:
        return float(extras["start"]), float(extras["end"]), float(extras["fps"])
    inputs = {s["input"] for a in document.get("animations", []) for s in a["samplers"]}
    accessors = document.get("accessors", [])
    start = min((float(accessors[i]["min"][0]) for i in inputs), default=0.0)
    end = max((float(accessors[i]["max"][0]) for i in inputs), default=0.0)
    return start, end, 24.0


def usd_rate(path: Path) -> float | None:
    """The stage's time codes per second (falling back to its frames per second): read with USD's own Python
    module where Blender has it, else from a .usda's layer metadata; None where neither can say."""
    try:
        from pxr import Usd  # full Blender builds ship it; the bpy module from PyPI does not
    except ImportError:
        Usd = None
    if Usd is not None:
        stage = Usd.Stage.Open(str(path))
        return float(stage.GetTimeCodesPerSecond() or stage.GetFramesPerSecond())
    if path.suffix.lower() not in (".usda", ".usd"):
        return None
    head = path.read_bytes()[:4096]
    if not head.startswith(b"#usda"):
        return None
    text = head.decode("utf-8", "replace")
    for key in ("timeCodesPerSecond", "framesPerSecond"):
        found = re.search(rf"\b{key}\s*=\s*([0-9.eE+-]+)", text)
        if found:
            return float(found.group(1))
    return None


def set_rate(scene, fps: float) -> None:
    """The scene's frame rate: whole frames per second (the glTF importer keys at ``fps * fps_base``)."""
    scene.render.fps = max(1, int(round(fps)))
    scene.render.fps_base = 1.0


def open_snippet(path, bpy=None) -> dict:
    """Import ``path`` (a .glb/.gltf or a .usd/.usda/.usdc) into the current scene with the snippet's rate and
    range; returns what it set: ``fps``, ``frame_start``, ``frame_end`` and the ``seconds`` those frames span."""
    if bpy is None:
        import bpy
    path = Path(path)
    suffix = path.suffix.lower()
    scene = bpy.context.scene
    if suffix in GLTF_SUFFIXES:
        start, end, fps = gltf_timing(gltf_json(path))
        set_rate(scene, fps)
        bpy.ops.import_scene.gltf(filepath=str(path))
        rate = scene.render.fps / scene.render.fps_base
        # the importer keys time t at frame t x rate: the range from the first sample to the last
        scene.frame_start = int(math.floor(start * rate + 1e-6))
        scene.frame_end = int(math.ceil(end * rate - 1e-6))
    elif suffix in USD_SUFFIXES:
        fps = usd_rate(path)
        if fps is not None:
            set_rate(scene, fps)
        else:
            print(f"blender_import: {path.name}: no rate readable here (a .usdc without USD's Python module); "
                  f"the scene keeps {scene.render.fps} fps", file=sys.stderr)
        # one frame per time code, the range from the stage's start and end time codes
        bpy.ops.wm.usd_import(filepath=str(path), set_frame_range=True)
    else:
        raise ValueError(f"{path}: not a .glb, .gltf or .usd* file")
    scene.frame_set(scene.frame_start)
    rate = scene.render.fps / scene.render.fps_base
    return {"file": str(path), "fps": rate, "frame_start": scene.frame_start, "frame_end": scene.frame_end,
            "seconds": round((scene.frame_end - scene.frame_start) / rate, 3)}


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="blender --python blender_import.py --",
                                     description="Import a snippet's .glb or .usd with its frame range and rate.")
    parser.add_argument("files", nargs="+", help="a snippet.glb, snippet.usda, ...")
    parser.add_argument("--save", help="then save the scene as this .blend")
    args = parser.parse_args(argv)
    import bpy

    for name in args.files:
        if not Path(name).is_file():
            print(f"blender_import: {name}: no such file", file=sys.stderr)
            return 2
    for name in args.files:
        print(f"blender_import: {json.dumps(open_snippet(name, bpy))}")
    if args.save:
        bpy.ops.wm.save_as_mainfile(filepath=str(Path(args.save).resolve()))
    return 0


def _in_blender() -> bool:
    try:
        import bpy  # noqa: F401
    except ImportError:
        return False
    return True


if __name__ == "__main__":
    if not _in_blender():  # `python -m app.export.blender_import`: where the script is, for `blender --python`
        print(Path(__file__).resolve())
        sys.exit(0)
    sys.exit(main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []))
