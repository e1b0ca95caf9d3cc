"""A plain (non-editable) install works: the wheel carries every shipped file, and the installed ``snippet``
runs from a folder that is not the checkout.

The wheel is built from this checkout and installed with ``pip install --no-deps --target``: the project's
dependencies are the ones this environment has, the project's own code and data only what the wheel holds.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _pip(*args: str, cwd: Path) -> None:
    result = subprocess.run([sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input", *args],
                            cwd=cwd, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """``(wheel, site)``: the built wheel and the folder it was installed into."""
    work = tmp_path_factory.mktemp("install")
    source = work / "source"  # a copy of the tracked files: the build never writes into the checkout
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for name in filter(None, files.decode().split("\0")):
        if (ROOT / name).is_file():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            (source / name).write_bytes((ROOT / name).read_bytes())
    _pip("wheel", "--no-deps", "--no-build-isolation", "-w", str(work / "dist"), str(source), cwd=work)
    (wheel,) = (work / "dist").glob("*.whl")
    site = work / "site"
    _pip("install", "--no-deps", "--target", str(site), str(wheel), cwd=work)
    return wheel, site


def _snippet(site: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    env.update(PYTHONPATH=str(site), SNIPPET_THREE=str(ROOT / "node_modules" / "three"))
    return subprocess.run([sys.executable, str(site / "bin" / "snippet"), *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def test_the_wheel_carries_the_shipped_files(installed):
    wheel, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {"specs/restaurant.yaml", "specs/kitchen.yaml", "examples/take-orders.json",
               "examples/scenes/restaurant-corner.json", "generator/models/kitchen.pt", "generator/models/venues.pt",
               "app/export/viewer.js", "app/interactive/play.html", "app/interactive/play.js",
               "snippet/schemas/snippet.schema.json", "snippet/schemas/scene.schema.json", "dsl/expressions.lark",
               "dsl/schemas/spec.schema.json", "generator/schemas/dataset.schema.json"}
    assert shipped <= names, sorted(shipped - names)
    assert not [n for n in names if n.startswith("tests/")]


def test_the_installed_code_is_the_one_that_runs(installed, tmp_path):
    _, site = installed
    env = {**os.environ, "PYTHONPATH": str(site)}
    result = subprocess.run([sys.executable, "-c", "import app, snippet.resources as r; print(app.__file__); "
                             "print(r.specs_folder()); print(r.models_folder())"],
                            cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert all(Path(line).is_relative_to(site) for line in result.stdout.split()), result.stdout


def test_compile_a_shipped_spec_from_another_folder(installed, tmp_path):
    _, site = installed
    spec = site / "specs" / "restaurant.yaml"
    result = _snippet(site, tmp_path, "compile", str(spec), "--json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["venue"] == "restaurant"


def test_run_the_main_job_from_another_folder(installed, tmp_path):
    _, site = installed
    result = _snippet(site, tmp_path, "run", "--activity", "serve food", "-o", "out", "--max-keyframes", "3",
                      "--iterations", "200", "--quiet")
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "out" / "report.json").read_text(encoding="utf-8"))
    # shipped files are shown as in a checkout: relative to the installed packages' folder
    assert report["spec"]["file"] == "specs/restaurant.yaml"
    assert report["model"]["file"] == "generator/models/venues.pt"
    assert {"snippet.json", "snippet.html", "snippet.glb", "snippet.gif", "keyframes.png"} <= {
        p.name for p in (tmp_path / "out").iterdir()}
