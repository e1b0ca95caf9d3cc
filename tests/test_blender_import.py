"""app/export/blender_import.py, the script a user runs in Blender to open a snippet's .glb or .usd with the
snippet's frame range and rate (Blender's own importers leave the range at 1-250 and the rate at 24 fps: see the
script's docstring; benchmarks/blender_check.py runs it in Blender itself). Here, without Blender: what it reads
from the files, and what it asks of Blender, in order, through a stand-in for ``bpy``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from app.animation import animate
from app.export import blender_import, gltf, usd
from dsl.spec import load_spec
from snippet.io import read_snippet

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    snippet, spec = read_snippet(ROOT / "tests" / "data" / "serve-food-posed.json"), load_spec(
        ROOT / "specs" / "restaurant.yaml")
    animation = animate(snippet, spec)
    folder = tmp_path_factory.mktemp("blender")
    glb = folder / "snippet.glb"
    glb.write_bytes(gltf.export_glb(snippet, spec, animation))
    usda = folder / "snippet.usda"
    usda.write_bytes(usd.export_usd(snippet, spec, animation, ".usda"))
    return glb, usda, animation


class FakeBpy:
    """Records what the script asks of Blender: the scene's rate when each importer runs, and the range after."""

    def __init__(self):
        self.calls = []
        render = SimpleNamespace(fps=24, fps_base=1.0)
        self.context = SimpleNamespace(scene=SimpleNamespace(render=render, frame_start=1, frame_end=250,
                                                             frame_set=lambda f: self.calls.append(("frame", f))))
        self.ops = SimpleNamespace(
            import_scene=SimpleNamespace(gltf=lambda filepath: self.calls.append(("gltf", render.fps))),
            wm=SimpleNamespace(usd_import=self._usd))

    def _usd(self, filepath, set_frame_range):
        self.calls.append(("usd", self.context.scene.render.fps, set_frame_range))
        self.context.scene.frame_start, self.context.scene.frame_end = 0, 862  # as Blender's importer does


def test_the_script_reads_the_range_and_rate_from_the_files(files):
    glb, usda, animation = files
    start, end, fps = blender_import.gltf_timing(blender_import.gltf_json(glb))
    assert (start, fps) == (0.0, 20.0) and end == pytest.approx(float(animation.times[-1]))
    assert blender_import.usd_rate(usda) == 20.0  # the stage's timeCodesPerSecond (framesPerSecond says 20 too)


def test_the_script_sets_the_rate_before_importing_and_the_range_after(files):
    glb, usda, animation = files
    bpy = FakeBpy()
    done = blender_import.open_snippet(glb, bpy)
    # the glTF importer keys time t at frame t x the scene's rate: 20 when it runs, so one frame per sample
    assert bpy.calls[0] == ("gltf", 20)
    last = round(float(animation.times[-1]) * 20)
    assert (done["fps"], done["frame_start"], done["frame_end"]) == (20.0, 0, last)
    assert done["seconds"] == pytest.approx(float(animation.times[-1]), abs=0.05)
    bpy = FakeBpy()
    done = blender_import.open_snippet(usda, bpy)
    assert bpy.calls[0] == ("usd", 20, True) and done["fps"] == 20.0


def test_the_script_says_where_it_is_outside_blender_and_refuses_other_files(tmp_path):
    out = subprocess.run([sys.executable, "-m", "app.export.blender_import"], capture_output=True, text=True,
                         cwd=ROOT, timeout=60)
    assert out.returncode == 0 and Path(out.stdout.strip()) == ROOT / "app" / "export" / "blender_import.py"
    other = tmp_path / "snippet.obj"
    other.write_text("")
    with pytest.raises(ValueError, match="not a .glb"):
        blender_import.open_snippet(other, FakeBpy())
