"""Blender as a user opens the files (`make bench-blender`): `make run`'s snippet.glb, and snippet.usda, imported into
Blender (its Python module `bpy`, from PyPI, in .venv-blender: `make blender`).

Run with .venv-blender/bin/python (it needs bpy and nothing of the project):

    .venv-blender/bin/python benchmarks/blender_check.py out/serve-food [--no-render]

What it measures, from the glTF file's own JSON as the truth it compares against:

* the .glb: bpy.ops.import_scene.gltf; one armature per character (the file's skins), each armature's bones; the
  actions (one per character plus one per status span: each of the file's animations must be found among the
  imported actions) and how far they reach (they must cover the whole snippet: its last sample time at the
  scene's frame rate); the scene's frame range and rate as imported (reported: Blender's importer sets neither,
  1-250 at 24 fps); import seconds (CPU). Then again through app/export/blender_import.py, the script a user runs
  in Blender (``blender --python "$(python -m app.export.blender_import)" -- snippet.glb``): the scene's rate must
  be the file's (its scene extras' ``fps``) and its range the whole snippet.
* the .usda (where the folder has one): bpy.ops.wm.usd_import; armatures, skinned meshes, actions, the scene's
  frame range and rate as imported (the range from the stage's time codes; the rate stays 24 fps though the stage
  says 20), and through the script (the stage's rate).
* one .bvh (where the folder has them): bpy.ops.import_anim.bvh at scale 0.01; the armature, its bones, the
  frames, the scene's rate and range as the importer sets them, the hips' height at the first frame.
* three frames of the .glb's scene rendered (Workbench where Blender can draw here, else Cycles on the CPU) into
  docs/images/blender-<n>.png, at the times the README's viewer screenshots are taken.

Results: benchmarks/results/blender.json. Exit 1 when a check fails (the JSON says which).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import struct
import sys
import time
from pathlib import Path

import bpy

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "blender.json"
SCRIPT = ROOT / "app" / "export" / "blender_import.py"  # Blender's Python alone: loaded by its path, not app's
IMAGES = ROOT / "docs" / "images"
SHOT_FRACTIONS = (0.12, 0.5, 0.85)  # of the snippet's duration: the three frames (the README's viewer shots too)


def cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def glb_json(path: Path) -> dict:
    data = path.read_bytes()
    magic, version, _ = struct.unpack_from("<4sII", data, 0)
    if magic != b"glTF" or version != 2:
        raise SystemExit(f"{path}: not a glTF 2.0 binary file")
    length, kind = struct.unpack_from("<I4s", data, 12)
    return json.loads(data[20:20 + length].decode("utf-8"))


def import_script():
    """app/export/blender_import.py as a module (it imports nothing of the project)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("blender_import", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def scene_timing() -> dict:
    scene = bpy.context.scene
    return {"fps": scene.render.fps / scene.render.fps_base, "frame_start": scene.frame_start,
            "frame_end": scene.frame_end}


def with_script(path: Path, fps: float, end: float) -> dict:
    """The file opened by the import script: the scene's rate and range, and whether they show the snippet (the
    rate the file's, the range from its first sample's frame to its last's)."""
    empty_scene()
    opened = import_script().open_snippet(path, bpy)
    timing = scene_timing()
    needed = math.floor(end * fps + 1e-6)
    actions_end = max((float(a.frame_range[1]) for a in bpy.data.actions), default=0.0)
    return {**timing, "frame_end_needed": needed, "actions_frame_end": round(actions_end, 2),
            "script_says": opened,
            "shows_the_whole_snippet_at_its_rate": abs(timing["fps"] - fps) < 1e-6 and timing["frame_start"] <= 0
            and timing["frame_end"] >= needed and abs(actions_end - needed) <= 1}


def empty_scene() -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)


def armatures() -> list:
    return [o for o in bpy.data.objects if o.type == "ARMATURE"]


def check_glb(path: Path) -> dict:
    gltf = glb_json(path)
    skins = gltf.get("skins", [])
    animations = [a.get("name", "") for a in gltf.get("animations", [])]
    # the snippet's end: the largest time of any animation sampler's input
    inputs = {s["input"] for a in gltf.get("animations", []) for s in a["samplers"]}
    end = max((float(gltf["accessors"][i]["max"][0]) for i in inputs), default=0.0)
    empty_scene()
    start = cpu_seconds()
    wall = time.perf_counter()
    bpy.ops.import_scene.gltf(filepath=str(path))
    seconds, wall = cpu_seconds() - start, time.perf_counter() - wall
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    found = armatures()
    actions = sorted(a.name for a in bpy.data.actions)
    missing = [name for name in animations if not any(action.startswith(name) or name in action for action in actions)]
    frame_end_needed = math.floor(end * fps + 1e-6)
    # the importer keys each action at time × the scene's rate; an action's range is what a user can play
    action_end = max((float(a.frame_range[1]) for a in bpy.data.actions), default=0.0)
    result = {
        "file": str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path),
        "import_cpu_seconds": round(seconds, 2), "import_wall_seconds": round(wall, 2),
        "skins_in_file": len(skins), "armatures": len(found),
        "armature_names": sorted(o.name for o in found),
        "bones_per_armature": sorted({len(o.data.bones) for o in found}),
        "animations_in_file": len(animations), "actions": len(actions), "action_names": actions,
        "animations_without_an_action": missing,
        "meshes": sum(1 for o in bpy.data.objects if o.type == "MESH"),
        "skinned_meshes": sum(1 for o in bpy.data.objects if o.type == "MESH"
                              and any(m.type == "ARMATURE" for m in o.modifiers)),
        "scene_fps": fps, "frame_start": scene.frame_start, "frame_end": scene.frame_end,
        "snippet_seconds": round(end, 3), "frame_end_needed": frame_end_needed,
        "actions_frame_end": round(action_end, 2),
        # Blender's glTF importer (4.5) sets no scene range from any field of a file: it keeps 1-250 whatever the
        # file says (the snippet's range is in the scene's extras, imported as the scene's custom properties)
        "scene_frame_range_covers_snippet": scene.frame_start <= 1 and scene.frame_end >= frame_end_needed,
        "scene_custom_properties": sorted(k for k in scene.keys() if not k.startswith("_")),
    }
    extras = (gltf.get("scenes") or [{}])[0].get("extras", {})
    result["file_fps"] = extras.get("fps")
    result["with_import_script"] = with_script(path, float(extras.get("fps", 24.0)), end)
    result["checks"] = {
        "one armature per character": len(found) == len(skins) and len(skins) > 0,
        "every animation imported as an action": not missing and len(animations) > 0,
        "the actions cover the whole snippet": action_end >= frame_end_needed - 1,
        "with the import script: the whole snippet at the file's rate":
            result["with_import_script"]["shows_the_whole_snippet_at_its_rate"],
    }
    return result


def usda_rate(path: Path) -> float | None:
    return import_script().usd_rate(path)


def check_usd(path: Path) -> dict:
    empty_scene()
    start = cpu_seconds()
    bpy.ops.wm.usd_import(filepath=str(path))
    seconds = cpu_seconds() - start
    scene = bpy.context.scene
    found = armatures()
    result = {
        "file": str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path),
        "import_cpu_seconds": round(seconds, 2), "armatures": len(found),
        "bones_per_armature": sorted({len(o.data.bones) for o in found}),
        "meshes": sum(1 for o in bpy.data.objects if o.type == "MESH"),
        "skinned_meshes": sum(1 for o in bpy.data.objects if o.type == "MESH"
                              and any(m.type == "ARMATURE" for m in o.modifiers)),
        "actions": len(bpy.data.actions),
        "scene_fps": scene.render.fps / scene.render.fps_base,
        "frame_start": scene.frame_start, "frame_end": scene.frame_end,
    }
    rate = usda_rate(path)
    result["stage_fps"] = rate
    if rate:
        end = scene.frame_end / rate  # the importer's range: the stage's time codes, one frame each
        result["with_import_script"] = with_script(path, rate, end)
        result["checks"] = {"with the import script: the whole snippet at the stage's rate":
                            result["with_import_script"]["shows_the_whole_snippet_at_its_rate"]}
    return result


def check_bvh(path: Path) -> dict:
    """One character's .bvh through Blender's own BVH importer (scale 0.01: the file is in centimetres)."""
    empty_scene()
    text = path.read_text(encoding="utf-8")
    frames = int(text.split("Frames:")[1].split()[0])
    start = cpu_seconds()
    bpy.ops.import_anim.bvh(filepath=str(path), global_scale=0.01, update_scene_fps=True, update_scene_duration=True)
    seconds = cpu_seconds() - start
    scene = bpy.context.scene
    found = armatures()
    action = found[0].animation_data.action if found and found[0].animation_data else None
    # the hips' height at the first frame, in metres: the file's root position channel, read back by Blender
    scene.frame_set(scene.frame_start)
    hips = found[0].pose.bones[0] if found else None
    height = (found[0].matrix_world @ hips.head).z if hips else None
    return {"file": str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path),
            "import_cpu_seconds": round(seconds, 2), "armatures": len(found),
            "bones": len(found[0].data.bones) if found else 0, "frames_in_file": frames,
            "action_frames": (round(action.frame_range[1] - action.frame_range[0] + 1, 2) if action else None),
            "scene_fps": scene.render.fps / scene.render.fps_base,
            "frame_start": scene.frame_start, "frame_end": scene.frame_end,
            "hips_height_first_frame": round(height, 3) if height is not None else None}


def render_frames(path: Path, engine: str, size: tuple[int, int], duration: float) -> dict:
    """The .glb's scene at three times of its ``duration`` (seconds), from a camera above one corner looking at
    the middle of the room."""
    empty_scene()
    bpy.ops.import_scene.gltf(filepath=str(path))
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    points = [o.matrix_world.translation for o in bpy.data.objects if o.type in ("ARMATURE", "MESH")
              and o.name not in ("floor", "walls")]
    cx = sum(p.x for p in points) / max(len(points), 1)
    cy = sum(p.y for p in points) / max(len(points), 1)
    camera_data = bpy.data.cameras.new("camera")
    camera_data.lens = 30
    camera = bpy.data.objects.new("camera", camera_data)
    scene.collection.objects.link(camera)
    # Blender is z-up; the glTF importer turns the file's y-up back to z-up
    camera.location = (cx + 4.2, cy - 5.2, 4.6)
    direction = (cx - camera.location[0], cy - camera.location[1], 0.6 - camera.location[2])
    from mathutils import Vector

    camera.rotation_euler = Vector(direction).to_track_quat("-Z", "Y").to_euler()
    scene.camera = camera
    sun_data = bpy.data.lights.new("sun", "SUN")
    sun_data.energy = 3.0
    sun = bpy.data.objects.new("sun", sun_data)
    sun.rotation_euler = (0.6, 0.2, 0.8)
    scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("world")
    world.color = (0.75, 0.78, 0.82)
    scene.world = world
    scene.render.engine = engine
    if engine == "CYCLES":
        scene.cycles.device = "CPU"
        scene.cycles.samples = 16
        scene.cycles.use_denoising = False
        world.use_nodes = True
        world.node_tree.nodes["Background"].inputs[0].default_value = (0.75, 0.78, 0.82, 1.0)
        world.node_tree.nodes["Background"].inputs[1].default_value = 1.0
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"  # 8-bit RGB, compressed: a README picture, not a plate
    scene.render.image_settings.color_depth = "8"
    scene.render.image_settings.compression = 100
    IMAGES.mkdir(parents=True, exist_ok=True)
    shots = []
    for n, fraction in enumerate(SHOT_FRACTIONS, start=1):
        seconds = round(fraction * duration, 2)  # benchmarks/viewer_shots.py's times
        frame = seconds * fps  # the importer keys time t at frame t × fps
        scene.frame_set(int(frame), subframe=frame - int(frame))
        target = IMAGES / f"blender-{n}.png"
        scene.render.filepath = str(target)
        start = cpu_seconds()
        bpy.ops.render.render(write_still=True)
        shots.append({"file": str(target.relative_to(ROOT)), "frame": round(frame, 2), "seconds": seconds,
                      "render_cpu_seconds": round(cpu_seconds() - start, 2)})
    return {"engine": engine, "size": list(size), "frames": shots}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", help="a `snippet run` folder with snippet.glb (and snippet.usda)")
    parser.add_argument("--no-render", action="store_true", help="skip the three rendered frames")
    parser.add_argument("--engine", choices=("auto", "BLENDER_WORKBENCH", "CYCLES"), default="auto")
    args = parser.parse_args(argv)
    folder = Path(args.folder).resolve()
    glb = folder / "snippet.glb"
    if not glb.is_file():
        print(f"error: {glb}: no such file (make run writes it)", file=sys.stderr)
        return 2
    result = {"blender": bpy.app.version_string, "python": sys.version.split()[0],
              "load_average": [round(x, 2) for x in os.getloadavg()], "glb": check_glb(glb)}
    usda = folder / "snippet.usda"
    if usda.is_file():
        result["usd"] = check_usd(usda)
    bvhs = sorted(folder.glob("*.bvh"))
    if bvhs:
        result["bvh"] = check_bvh(bvhs[0])
    if not args.no_render:
        engines = ["BLENDER_WORKBENCH", "CYCLES"] if args.engine == "auto" else [args.engine]
        problems = []
        for engine in engines:
            try:
                result["render"] = render_frames(glb, engine, (960, 600), result["glb"]["snippet_seconds"])
                break
            except Exception as error:  # Workbench needs an OpenGL context, which a headless machine may lack
                problems.append(f"{engine}: {error}")
        if problems:
            result["render_problems"] = problems
    checks = {**result["glb"]["checks"], **{f"usd: {k}": v for k, v in result.get("usd", {}).get("checks", {}).items()}}
    result["passed"] = all(checks.values())
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print(json.dumps({"checks": checks, "armatures": result["glb"]["armatures"], "actions": result["glb"]["actions"],
                      "scene frame range": [result["glb"]["frame_start"], result["glb"]["frame_end"]],
                      "with the import script": {k: result["glb"]["with_import_script"][k]
                                                 for k in ("fps", "frame_start", "frame_end")},
                      "actions' end": result["glb"]["actions_frame_end"],
                      "usd": result.get("usd"), "bvh": result.get("bvh"),
                      "render": result.get("render", result.get("render_problems"))},
                     indent=2))
    print(f"wrote {RESULTS.relative_to(ROOT)}")
    return 0 if result["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
