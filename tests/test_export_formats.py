"""`snippet export --format glb|bvh|usd` and `snippet run --formats ...,bvh,usd` (app/commands.py, app/make.py): each
writes what it says, the files read back, and bad input is one message, exit 2, nothing written."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from app.cli import main
from app.make import make_snippet, parse_formats
from snippet.io import read_snippet, write_snippet

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bvh import parse_bvh  # noqa: E402  (the BVH reader written there, independent of the writer)

ROOT = Path(__file__).resolve().parent.parent
POSED = ROOT / "tests" / "data" / "serve-food-posed.json"
CHARACTERS = ["customer1.bvh", "customer2.bvh", "waitress.bvh"]


@pytest.fixture()
def posed(tmp_path):
    path = tmp_path / "s.json"
    write_snippet(read_snippet(POSED), path)
    return path


@pytest.mark.parametrize("name", ["s.usda", "s.usdc"])
def test_export_usd(posed, tmp_path, capsys, name):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom, UsdSkel

    from app.export import usd

    out = tmp_path / name
    assert main(["export", str(posed), "--format", "usd", "-o", str(out)]) == 0
    assert "3 skinned characters" in capsys.readouterr().out
    stage = Usd.Stage.Open(str(out))
    assert usd.check_stage(stage) == []
    assert UsdGeom.GetStageUpAxis(stage) == "Z"
    assert len([p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)]) == 3
    assert out.read_bytes()[:8] == (b"#usda 1." if name.endswith("a") else b"PXR-USDC")


def test_export_bvh_writes_one_file_per_character(posed, tmp_path, capsys):
    out = tmp_path / "bvh"
    assert main(["export", str(posed), "--format", "bvh", "-o", str(out)]) == 0
    assert "customer1.bvh, customer2.bvh, waitress.bvh" in capsys.readouterr().out
    assert sorted(p.name for p in out.glob("*.bvh")) == CHARACTERS
    joints, frame_time, frames = parse_bvh((out / "waitress.bvh").read_text())
    assert joints[0].name == "hips" and frame_time == pytest.approx(0.05) and len(frames) > 100
    # again: refused without --force, replaced with it
    assert main(["export", str(posed), "--format", "bvh", "-o", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["export", str(posed), "--format", "bvh", "-o", str(out), "--force", "--keyframes-only"]) == 0
    _, frame_time, frames = parse_bvh((out / "waitress.bvh").read_text())
    assert frame_time == pytest.approx(2.0) and len(frames) == len(read_snippet(POSED).keyframes)


@pytest.mark.parametrize("argv, expected", [
    (["--format", "usd", "-o", "{tmp}/s.glb"], "a USD file's name ends in .usda, .usdc, .usd"),
    (["--format", "bvh", "-o", "{tmp}/s.bvh"], "--format bvh writes a folder"),
    (["--format", "fbx", "-o", "{tmp}/s.fbx"], "invalid choice: 'fbx'"),
    (["--format", "glb", "-o", "{tmp}"], "is a folder"),
])
def test_export_bad_output_is_one_message_and_exit_2(posed, tmp_path, capsys, argv, expected):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    try:
        code = main(["export", str(posed), *argv])
    except SystemExit as exit_:  # argparse's own errors
        code = exit_.code
    err = capsys.readouterr().err
    assert code == 2 and expected in err and "Traceback" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]  # nothing written


@pytest.mark.parametrize("kind, out", [("usd", "s.usda"), ("bvh", "bvh")])
def test_export_of_a_snippet_without_poses_writes_nothing(tmp_path, capsys, kind, out):
    code = main(["export", str(ROOT / "examples" / "serve-food.json"), "--format", kind, "-o", str(tmp_path / out)])
    err = capsys.readouterr().err
    assert code == 2 and "no poses" in err and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []


def test_run_formats_name_bvh_and_usd():
    assert parse_formats("default") == ("keyframes", "snippet", "pictures", "gif", "html", "glb")
    assert parse_formats("snippet,usd,bvh") == ("snippet", "bvh", "usd")
    assert "bvh" in parse_formats("all") and "usd" in parse_formats("all")


def test_run_makes_bvh_and_usd(tiny_model_path, tmp_path, capsys):
    """The end-to-end run with a tiny model: --formats snippet,bvh,usd gives snippet.json, a BVH per character and
    snippet.usda, and nothing drawn."""
    made = make_snippet("serve food", 0, model=tiny_model_path, formats=parse_formats("snippet,bvh,usd"),
                        iterations=60, max_keyframes=3)
    posed = read_snippet_from(made.files["snippet.json"], tmp_path)
    characters = sorted(i for i in posed.instance_ids
                        if any(type(f[i]).__name__ == "CharacterPose" for f in posed.poses if i in f))
    assert sorted(made.files) == sorted(["snippet.json", "snippet.usda", "report.json",
                                         *[f"{c}.bvh" for c in characters]])
    assert made.files["snippet.usda"].startswith(b"#usda 1.0")
    code = main(["run", "--activity", "serve food", "--model", str(tiny_model_path), "--iterations", "60",
                 "--max-keyframes", "3", "--formats", "bvh,gltf", "-o", str(tmp_path / "x"), "--quiet"])
    assert code == 2 and "unknown format 'gltf'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def read_snippet_from(data: bytes, folder: Path):
    path = folder / "made.json"
    path.write_bytes(data)
    return read_snippet(path)
