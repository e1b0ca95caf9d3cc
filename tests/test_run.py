"""`snippet run` end to end with a tiny generator: every file, the report, determinism, --force, bad input, failures."""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import re
import shutil
from pathlib import Path

import pytest
from PIL import Image

import generator.checkpoint
import snippet.resources
from app.cli import main
from app.run import MAX_DRAWS, PHASES, draw_keyframes
from constraints.compiler import compile_constraints
from dsl.spec import load_spec
from generator.checkpoint import load_model
from snippet import guard
from snippet.errors import UserError
from snippet.io import read_snippet

ROOT = Path(__file__).resolve().parent.parent
RESTAURANT = ROOT / "specs" / "restaurant.yaml"
LABEL = "serve food"
ITERATIONS = 60  # a small budget: the test is about the files, not the quality of the placement
MAX_KEYFRAMES = 3
FILES = {"keyframes.json", "snippet.json", "report.json", "keyframes.png", "snippet.gif", "snippet.html",
         "snippet.glb"}


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def model(tiny_model_path, tmp_path_factory) -> Path:
    """The tiny model as the only shipped one (a copy in a folder of its own)."""
    folder = tmp_path_factory.mktemp("models")
    shutil.copy(tiny_model_path, folder / "tiny.pt")
    return folder / "tiny.pt"


@pytest.fixture(scope="module")
def seed(model) -> int:
    """The first seed whose keyframes (the first sample the restaurant spec compiles) are two or more, each
    with a few instances: a walk to animate, something to draw, and a quick test."""
    spec = load_spec(RESTAURANT)
    trained = load_model(model)
    for s in range(50):
        try:
            keyframes = draw_keyframes(trained.model, LABEL, s, MAX_KEYFRAMES, spec).sample.keyframes
        except UserError:
            continue
        if len(keyframes) >= 2 and all(0 < len(f.nodes) <= 12 for f in keyframes):
            return s
    pytest.fail("no seed in 0..49 gives the tiny model a sample fit for this test")


def _ship_only(patch, model: Path) -> None:
    """Make ``model``'s folder the shipped models' folder."""
    patch.setattr(snippet.resources, "models_folder", lambda: model.parent)
    patch.setattr(generator.checkpoint, "models_folder", lambda: model.parent)


def _run(out: Path, *extra: str, model: Path | None = None, seed: int = 0) -> int:
    argv = ["run", "--activity", LABEL, "--seed", str(seed), "--iterations", str(ITERATIONS),
            "--max-keyframes", str(MAX_KEYFRAMES), "-o", str(out), *extra]
    return main(argv + (["--model", str(model)] if model else []))


@pytest.fixture(scope="module")
def ran(model, seed, tmp_path_factory):
    """One run with the default model (the tiny one shipped in a monkeypatched models folder), into a folder
    whose parent does not exist yet."""
    out = tmp_path_factory.mktemp("run") / "new" / "serve-food"
    stdout, stderr = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as patch:
        _ship_only(patch, model)
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            code = _run(out, seed=seed)
    return code, out, stdout.getvalue(), stderr.getvalue()


def test_every_file_is_written_and_valid(ran, seed):
    code, out, stdout, _ = ran
    assert code == 0, stdout
    names = {p.name for p in out.iterdir()}
    keyframes = read_snippet(out / "keyframes.json")
    posed = read_snippet(out / "snippet.json")
    assert keyframes.poses is None and posed.poses is not None
    assert posed.keyframes == keyframes.keyframes and posed.label == LABEL and posed.venue == "restaurant"
    pictures = {f"keyframe-{k + 1:02d}.png" for k in range(len(posed.keyframes))}
    assert names == FILES | pictures | {guard.MANIFEST}
    for name in pictures | {"keyframes.png"}:
        with Image.open(out / name) as image:
            image.load()
            assert image.format == "PNG" and image.width > 500
    with Image.open(out / "keyframes.png") as grid, Image.open(out / "keyframe-01.png") as first:
        assert grid.height >= first.height * ((len(pictures) + 1) // 2)
    with Image.open(out / "snippet.gif") as gif:
        assert gif.format == "GIF" and gif.n_frames > 1
    glb = (out / "snippet.glb").read_bytes()
    assert glb[:4] == b"glTF" and int.from_bytes(glb[4:8], "little") == 2
    assert int.from_bytes(glb[8:12], "little") == len(glb)
    html = (out / "snippet.html").read_text(encoding="utf-8")
    assert "<canvas" in html or "snippetViewer" in html
    assert not re.search(r"<script[^>]*\bsrc\s*=\s*[\"']?https?://", html, re.IGNORECASE)
    assert not [p for p in out.parent.iterdir() if p.name != out.name]  # no staging folder left beside it


def test_the_report_says_what_was_done(ran, seed, model):
    _, out, _, _ = ran
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    posed = read_snippet(out / "snippet.json")
    assert report["activity"] == LABEL and report["venue"] == "restaurant"
    assert report["seeds"] == {"generator": seed, "solver": seed}
    assert report["model"]["sha256"] == _sha256(model) and report["model"]["file"] == str(model)
    assert report["spec"] == {"file": "specs/restaurant.yaml", "sha256": _sha256(RESTAURANT)}
    assert report["solver"]["iterations"] == ITERATIONS and report["solver"]["backend"] == "anneal"
    compiled = compile_constraints(load_spec(RESTAURANT), posed.keyframes)
    assert report["constraints"]["total"] == len(compiled.constraints)
    assert 0 <= report["constraints"]["satisfied"] <= report["constraints"]["total"]
    assert sum(k["total"] for k in report["keyframes"]) == report["constraints"]["total"]
    assert len(report["unmet"]) == report["constraints"]["total"] - report["constraints"]["satisfied"]
    assert isinstance(report["collisions"], list)
    assert report["generation"]["keyframes"] == len(posed.keyframes) <= MAX_KEYFRAMES
    assert report["generation"]["draws"] == len(report["generation"]["rejected"]) + 1
    assert set(report["files"]) == {p.name for p in out.iterdir()} - {"report.json", guard.MANIFEST}
    assert all(_sha256(out / name) == digest for name, digest in report["files"].items())
    assert {"python", "torch", "numpy", "three"} <= set(report["versions"])
    assert set(report["timings"]) == set(PHASES) - {"write"} | {"total"}
    assert all(seconds >= 0 for seconds in report["timings"].values())


def test_progress_goes_to_stderr_and_a_summary_to_stdout(ran):
    _, out, stdout, stderr = ran
    for i, _ in enumerate(PHASES):
        assert f"[{i + 1}/{len(PHASES)}]" in stderr
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    for k, entry in enumerate(report["keyframes"]):  # one line per keyframe, with its constraints
        assert f"{k + 1:2d} [{entry['satisfied']:3d}/{entry['total']:<3d}] {entry['what']}" in stdout
    c = report["constraints"]
    assert f"constraints met (the solver's costs): {c['satisfied']}/{c['total']}" in stdout
    # the verdict is the independent check's: its first line, as report.json has it
    verdict = report["plausibility"]
    assert ("plausibility: passed" in stdout) == verdict["passed"]
    if not verdict["passed"]:
        assert f"plausibility: {len(verdict['failures'])} failure" in stdout
    assert all(f["kind"] in ("collision", "walker-collision", "walker-clearance") for f in report["collisions"])
    assert f"wrote {out}/" in stdout
    assert len(stdout.splitlines()) <= 30  # one screen


def test_the_files_are_those_the_single_commands_make(ran, seed, tmp_path):
    _, out, _, _ = ran
    again = tmp_path / "again.json"
    assert main(["instantiate", str(out / "keyframes.json"), "--spec", str(RESTAURANT), "--seed", str(seed),
                 "--iterations", str(ITERATIONS), "-o", str(again), "--quiet"]) == 0
    assert again.read_bytes() == (out / "snippet.json").read_bytes()
    assert main(["export", str(out / "snippet.json"), "-o", str(tmp_path / "x.glb")]) == 0
    assert (tmp_path / "x.glb").read_bytes() == (out / "snippet.glb").read_bytes()
    assert main(["view", str(out / "snippet.json"), "-o", str(tmp_path / "x.html")]) == 0
    assert (tmp_path / "x.html").read_bytes() == (out / "snippet.html").read_bytes()
    assert main(["render", str(out / "snippet.json"), "-o", str(tmp_path / "pictures")]) == 0
    for picture in (tmp_path / "pictures").iterdir():
        if picture.name == guard.MANIFEST:  # render's lists its own files, the run's all of the run's
            continue
        assert picture.read_bytes() == (out / picture.name).read_bytes(), picture.name


def test_an_existing_folder_is_kept_without_force_and_replaced_with_it(ran, model, seed, tmp_path, capsys):
    _, first, _, _ = ran
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("keep me")
    assert _run(out, model=model, seed=seed) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["mine.txt"]
    # --force replaces only a folder snippet wrote: the user's is refused before any work
    assert _run(out, "--force", "--quiet", model=model, seed=seed) == 2
    assert "not a folder snippet wrote" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["mine.txt"]
    (out / "mine.txt").unlink()
    out.rmdir()
    shutil.copytree(first, out)  # a folder snippet wrote (its manifest came along)
    # with --force: replaced whole, and the same seed gives the same bytes as the first run
    assert _run(out, "--force", "--quiet", model=model, seed=seed) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in first.iterdir())
    for path in first.iterdir():
        if path.name not in ("report.json", guard.MANIFEST):  # the manifest holds report.json's hash
            assert (out / path.name).read_bytes() == path.read_bytes(), path.name
    a, b = (json.loads((d / "report.json").read_text(encoding="utf-8")) for d in (first, out))
    assert a.pop("timings").keys() == b.pop("timings").keys()
    assert a == b
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_an_unknown_activity_lists_the_known_ones(model, tmp_path, capsys):
    assert main(["run", "--activity", "juggling", "--model", str(model), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "unknown activity 'juggling'" in err and "'serve food'" in err and "'take orders'" in err
    assert "Traceback" not in err and not (tmp_path / "out").exists()


def test_an_unknown_activity_lists_what_the_default_models_know(model, tmp_path, capsys, monkeypatch):
    _ship_only(monkeypatch, model)
    assert main(["run", "--activity", "juggling", "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "unknown activity 'juggling'" in err and "'serve food'" in err and "'take orders'" in err


def test_an_unknown_venue_lists_the_shipped_ones(model, tmp_path, capsys):
    assert _run(tmp_path / "out", "--venue", "moon base", model=model) == 2
    err = capsys.readouterr().err
    assert "unknown venue 'moon base'" in err
    assert all(venue in err for venue in ("restaurant", "kitchen", "barber shop"))
    assert not (tmp_path / "out").exists()


def test_keyframes_another_venue_cannot_compile_get_one_message(model, seed, tmp_path, capsys):
    assert _run(tmp_path / "out", "--venue", "kitchen", "--quiet", model=model, seed=seed) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: the keyframes generated for 'serve food' do not fit the kitchen spec")
    assert f"(and {MAX_DRAWS - 1} more draws failed too)" in err
    assert "--venue 'restaurant'" in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_an_output_path_that_is_a_file_is_refused(model, tmp_path, capsys):
    (tmp_path / "out").write_text("a file")
    assert _run(tmp_path / "out", "--force", model=model) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert (tmp_path / "out").read_text() == "a file"


def test_a_failure_midway_leaves_no_folder(model, seed, tmp_path, monkeypatch):
    from app.export import gltf

    def broken(*args, **kwargs):
        raise RuntimeError("the glTF writer broke")

    monkeypatch.setattr(gltf, "export_glb", broken)
    with pytest.raises(RuntimeError, match="glTF writer broke"):
        _run(tmp_path / "deeper" / "out", "--quiet", model=model, seed=seed)
    assert list(tmp_path.iterdir()) == []  # neither the folder, nor a staging folder, nor the new parent


def test_an_interrupted_forced_run_keeps_the_old_folder(model, seed, tmp_path, monkeypatch, capsys):
    from app.export import frames  # the run paints the GIF with it (its drawing process drew the background)

    out = tmp_path / "out"
    guard.write_folder({"old.txt": b"the previous run"}, out)  # a folder snippet wrote, so --force may replace it

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(frames, "gif_bytes", interrupted)
    assert _run(out, "--force", "--quiet", model=model, seed=seed) == 130
    assert "interrupted" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    assert sorted(p.name for p in out.iterdir()) == [guard.MANIFEST, "old.txt"]
    assert (out / "old.txt").read_bytes() == b"the previous run"


def test_a_sample_the_spec_refuses_is_drawn_again_from_the_same_stream(monkeypatch):
    # a scripted sampler: the model's quality decides how often this happens, not whether it is handled
    import generator.sampling
    from generator.sampling import SampleResult
    from snippet.model import KeyframeDescription

    nodes = [("c", "customer"), ("s1", "chair"), ("s2", "chair")]
    two_seats = KeyframeDescription.build(nodes, [("c", "s1", "sit on"), ("c", "s2", "sit on")])
    one_seat = KeyframeDescription.build(nodes, [("c", "s1", "sit on")])
    script = [[two_seats], [one_seat, two_seats], [one_seat], [two_seats]]
    seeds = []

    class Scripted:
        def __init__(self, model, label, rng, temperature):
            seeds.append(rng)
            self.draws = iter(script)

        def sample(self, max_keyframes):
            return SampleResult(next(self.draws), -1.0, [], "terminated")

    monkeypatch.setattr(generator.sampling, "Sampler", Scripted)
    spec = load_spec(RESTAURANT)
    drawn = draw_keyframes(None, LABEL, 7, MAX_KEYFRAMES, spec)
    assert drawn.sample.keyframes == [one_seat] and seeds == [7]  # the third draw of one seeded sampler
    assert len(drawn.rejected) == 2
    assert all(r.startswith("$.keyframes[") and "is attached to both" in r for r in drawn.rejected)
    assert len(drawn.compiled.constraints) > 0
    with pytest.raises(UserError, match=r"is attached to both .* \(and 1 more draws failed too\)"):
        draw_keyframes(None, LABEL, 7, MAX_KEYFRAMES, spec, draws=2)


def test_the_drawing_process_ends_with_a_run_that_fails_before_the_pictures(model, seed, tmp_path, monkeypatch):
    """`snippet run` draws its pictures in a second process started after loading; a run that fails midway
    leaves neither that process nor a folder."""
    import multiprocessing

    from app import run as end_to_end

    def broken(*args, **kwargs):
        raise RuntimeError("the solver broke")

    monkeypatch.setattr(end_to_end, "instantiate_keyframes", broken)
    with pytest.raises(RuntimeError, match="the solver broke"):
        _run(tmp_path / "out", "--quiet", model=model, seed=seed)
    assert multiprocessing.active_children() == [] and list(tmp_path.iterdir()) == []


def test_a_failure_in_the_drawing_process_is_the_runs(model, seed, tmp_path, monkeypatch):
    import multiprocessing

    from app.export import render

    def broken(self, *args, **kwargs):
        raise ValueError("the drawing broke")

    monkeypatch.setattr(render.KeyframePictures, "images", broken)  # inherited by the forked drawing process
    with pytest.raises(ValueError, match="the drawing broke"):
        _run(tmp_path / "out", "--quiet", model=model, seed=seed)
    assert multiprocessing.active_children() == [] and list(tmp_path.iterdir()) == []


def test_a_failure_in_the_generators_process_is_the_runs(model, seed, tmp_path, monkeypatch):
    """`snippet run` samples in a process of its own (the only one that imports torch); its error is the run's,
    and a failed run leaves neither that process, nor the drawing process, nor a folder."""
    import multiprocessing

    from app import run as end_to_end

    def broken(*args, **kwargs):
        raise RuntimeError("the sampler broke")

    monkeypatch.setattr(end_to_end, "draw_keyframes", broken)  # inherited by the forked generator's process
    with pytest.raises(RuntimeError, match="the sampler broke"):
        _run(tmp_path / "out", "--quiet", model=model, seed=seed)
    assert multiprocessing.active_children() == [] and list(tmp_path.iterdir()) == []


def test_the_runs_own_process_never_imports_torch_nor_matplotlib(model, seed, tmp_path):
    """The generator's process imports torch and samples, the drawing process imports matplotlib and draws the
    pictures: the run's own process, which every later stage waits for, imports neither (a second and half a
    second of its time)."""
    import os
    import subprocess
    import sys

    driver = ("import sys; from app.cli import main; code = main(sys.argv[1:]); "
              "print(code, 'torch' in sys.modules, 'matplotlib' in sys.modules)")
    argv = ["run", "--activity", LABEL, "--seed", str(seed), "--iterations", str(ITERATIONS), "--max-keyframes",
            str(MAX_KEYFRAMES), "--model", str(model), "-o", str(tmp_path / "out"), "--quiet"]
    done = subprocess.run([sys.executable, "-c", driver, *argv], cwd=ROOT, capture_output=True, text=True,
                          timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "0 False False"
    assert (tmp_path / "out" / "keyframes.png").is_file() and (tmp_path / "out" / "snippet.gif").is_file()
