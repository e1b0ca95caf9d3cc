"""Start-up: `snippet --help`, `snippet compile`, every refusal of a bad input and `snippet generate` run without the
heavy packages.

Each case runs :func:`app.cli.main` in one fresh interpreter (a subprocess, one for all the cases), and after each
case the test reads which of torch, matplotlib, scipy, shapely, networkx and ray are in ``sys.modules``: importing
any of them costs from a tenth of a second to seconds, and a refusal must come at once (README, "The main job and
start-up"). What is asserted is what was imported, never a time; ``make bench-run`` measures the times.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("torch", "matplotlib", "scipy", "shapely", "networkx", "ray")

# (case, argv, exit code, a part of what stderr (or, for exit 0, stdout) says)
CASES = [
    ("help", ["--help"], 0, "Generate and instantiate activity snippets."),
    ("compile", ["compile", "specs/restaurant.yaml"], 0, "venue 'restaurant' (specs/restaurant.yaml)"),
    ("compile a missing spec", ["compile", "missing.yaml"], 2, "missing.yaml: no such spec file"),
    ("generate an unknown activity", ["generate", "--activity", "juggle", "-o", "{tmp}/k.json"], 2,
     "unknown activity 'juggle'; the default models know: 'barber service'"),
    ("generate with a missing model", ["generate", "--activity", "serve food", "--model", "missing.pt", "-o",
                                       "{tmp}/k.json"], 2, "missing.pt: no such model file"),
    ("run an unknown activity", ["run", "--activity", "juggle", "-o", "{tmp}/out", "--quiet"], 2,
     "unknown activity 'juggle'"),
    ("run an activity the model does not know", ["run", "--activity", "juggle", "--model",
                                                 "examples/venues/models/clinic.pt", "-o", "{tmp}/out", "--quiet"],
     2, "examples/venues/models/clinic.pt knows: 'check in and wait'"),
    ("run in an unknown venue", ["run", "--activity", "serve food", "--venue", "moon base", "-o", "{tmp}/out",
                                 "--quiet"], 2, "unknown venue 'moon base'"),
    ("run an unknown format", ["run", "--activity", "serve food", "--formats", "png", "-o", "{tmp}/out",
                               "--quiet"], 2, "unknown format 'png'"),
    ("run with a missing scene", ["run", "--activity", "serve food", "--scene", "missing.json", "-o", "{tmp}/out",
                                  "--quiet"], 2, "missing.json: no such file"),
    ("batch an unknown activity", ["batch", "--activity", "juggle", "--count", "2", "-o", "{tmp}/batch",
                                   "--quiet"], 2, "unknown activity 'juggle'"),
    ("play an unknown activity", ["play", "--activity", "juggle"], 2, "unknown activity 'juggle'"),
    ("render a missing snippet", ["render", "missing.json", "-o", "{tmp}/pictures"], 2, "missing.json: no such file"),
    ("check a missing snippet", ["check", "missing.json"], 2, "missing.json: no such file"),
    ("view a missing snippet", ["view", "missing.json", "-o", "{tmp}/a.html"], 2, "missing.json: no such file"),
    ("export a missing snippet", ["export", "missing.json", "-o", "{tmp}/a.glb"], 2, "missing.json: no such file"),
    ("instantiate a missing file", ["instantiate", "missing.json", "--spec", "specs/restaurant.yaml", "-o",
                                    "{tmp}/s.json", "--quiet"], 2, "missing.json: no such file"),
    ("train on missing data", ["train", "--data", "missing.jsonl", "--out", "{tmp}/m.pt", "--quiet"], 2,
     "missing.jsonl: no such file"),
    ("evaluate missing data", ["eval", "--data", "missing.jsonl"], 2, "missing.jsonl: no such file"),
    # sampling itself is numpy's (generator.inference): generating keyframes imports none of them either
    ("generate keyframes", ["generate", "--activity", "serve food", "--max-keyframes", "3", "-o", "{tmp}/k.json"], 0,
     "k.json: 3 keyframes"),
]

# one interpreter runs every case in turn and reports, after each, its exit code, its output and the heavy
# packages imported so far (a case that imported one would show it in its own row)
DRIVER = """
import contextlib, io, json, sys
from app.cli import main
cases = json.loads(sys.argv[1])
rows = []
for argv in cases:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as stop:
            code = stop.code
    heavy = sorted({name.split(".")[0] for name in sys.modules} & set(sys.argv[2].split(",")))
    rows.append({"code": code, "out": out.getvalue(), "err": err.getvalue(), "heavy": heavy})
print(json.dumps(rows))
"""


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("startup")
    argvs = [[a.replace("{tmp}", str(tmp)) for a in argv] for _, argv, _, _ in CASES]
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "HOME": str(tmp), "SNIPPET_TRACEBACK": "1"}
    done = subprocess.run([sys.executable, "-c", DRIVER, json.dumps(argvs), ",".join(HEAVY)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return dict(zip([name for name, *_ in CASES], json.loads(done.stdout), strict=True))


@pytest.mark.parametrize(("name", "code", "says"), [(name, code, says) for name, _, code, says in CASES],
                         ids=[name for name, *_ in CASES])
def test_answered_without_the_heavy_packages(rows, name, code, says):
    row = rows[name]
    assert row["code"] == code, row
    assert says in (row["out"] if code == 0 else row["err"]), row
    if code == 2:
        assert row["err"].count("error: ") == 1 and "Traceback" not in row["err"], row
    assert row["heavy"] == [], f"{name}: imported {row['heavy']}"


def test_the_driver_would_see_a_heavy_import(tmp_path):
    """The measure can fail: a command that draws imports matplotlib, and the same driver reports it."""
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    snippet = ROOT / "tests" / "data" / "serve-food-posed.json"
    argv = [["render", str(snippet), "-o", str(tmp_path / "pictures"), "--no-gif"]]
    done = subprocess.run([sys.executable, "-c", DRIVER, json.dumps(argv), ",".join(HEAVY)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    row = json.loads(done.stdout)[0]
    assert row["code"] == 0 and "matplotlib" in row["heavy"], row
