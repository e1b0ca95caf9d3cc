"""Two venues the project does not ship, written from the docs alone (issue 14, Measure): a walk-in clinic's
waiting room and a cocktail bar (``examples/venues/``). Each spec compiles, its data script writes a dataset
the spec accepts, a tiny model trains on it in seconds, and ``snippet run --spec`` takes it end to end."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from constraints.testing import cost, costs, place

ROOT = Path(__file__).resolve().parents[1]
VENUES = ROOT / "examples" / "venues"
CLINIC = str(VENUES / "clinic-waiting-room.yaml")
BAR = str(VENUES / "cocktail-bar.yaml")
CASES = {
    "clinic": (CLINIC, "walk-in clinic", "check in and wait"),
    "bar": (BAR, "cocktail bar", "order a drink"),
}


def snippet(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "app", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


@pytest.mark.parametrize("venue", sorted(CASES))
def test_the_spec_compiles(venue):
    spec, name, _ = CASES[venue]
    done = snippet("compile", spec)
    assert done.returncode == 0, done.stderr
    assert f"venue '{name}'" in done.stdout
    assert "placement:" in done.stdout                     # the placement rules are listed


def make_data(venue, sequences, out):
    done = subprocess.run([sys.executable, str(VENUES / "make_data.py"), "--venue", venue, "--sequences",
                           str(sequences), "--seed", "0", "-o", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return [json.loads(line) for line in out.read_text().splitlines()]


def test_the_data_script_is_deterministic_and_in_the_dataset_format(tmp_path):
    first = make_data("bar", 6, tmp_path / "a.jsonl")
    make_data("bar", 6, tmp_path / "b.jsonl")
    assert (tmp_path / "a.jsonl").read_bytes() == (tmp_path / "b.jsonl").read_bytes()
    assert {line["split"] for line in first} == {"train", "validation", "test"}
    assert all(line["format"] == "activity-snippets/dataset" and line["venue"] == "cocktail bar" for line in first)
    assert len({line["id"] for line in first}) == 6


@pytest.mark.parametrize("venue", sorted(CASES))
def test_a_tiny_model_goes_through_run_with_the_spec(venue, tmp_path):
    spec, name, label = CASES[venue]
    data = tmp_path / "data.jsonl"
    make_data(venue, 12, data)
    stats = snippet("data", "stats", data, "--spec", spec)
    assert stats.returncode == 0, stats.stderr
    assert "every node, edge and status category is in" in stats.stdout

    model = tmp_path / "model.pt"
    trained = snippet("train", "--data", data, "--out", model, "--epochs", "1", "--hidden", "16",
                      "--rounds", "1", "--quiet")
    assert trained.returncode == 0, trained.stderr
    assert model.is_file()

    out = tmp_path / "out"
    ran = snippet("run", "--spec", spec, "--model", model, "--activity", label, "--seed", "0",
                  "--max-keyframes", "4", "--iterations", "300", "-o", out, "--quiet")
    assert ran.returncode == 0, ran.stderr
    for name_ in ("keyframes.json", "snippet.json", "report.json", "keyframes.png", "snippet.gif",
                  "snippet.html", "snippet.glb"):
        assert (out / name_).is_file(), name_
    report = json.loads((out / "report.json").read_text())
    assert report["venue"] == name
    assert isinstance(report["plausibility"]["passed"], bool)
    assert json.loads((out / "snippet.json").read_text())["venue"] == name

    checked = snippet("check", out, "--spec", spec)
    assert checked.returncode in (0, 1), checked.stderr
    assert (checked.returncode == 0) == report["plausibility"]["passed"]


# -- what the venues' own templates mean, on hand-placed instances ----------------------------------------


def test_a_receptionist_at_the_desk_corner_is_not_level_with_it():
    desk = place("reception desk")                          # 0.7 deep (x), 1.6 wide (y): back side at x = -0.35
    middle = place("receptionist", -0.6, 0.0, facing=0.0)
    corner = place("receptionist", -0.6, 0.8, facing=0.0)   # at the end of the back side
    assert cost(CLINIC, "on the side of", middle, desk) == 0.0
    assert costs(CLINIC, "on the side of", corner, desk)["position1"] == 0.0    # the nearest point is met ...
    got = costs(CLINIC, "on the side of", corner, desk)["level with the desk"]  # ... the middle is not
    assert math.isclose(got, 1 - math.exp(0.5 - 0.8), rel_tol=1e-6)


def test_a_stool_is_at_the_counter_front_only_when_close_and_not_under_it():
    counter = place("bar counter")                          # front side on x = +0.3, 2.8 m long
    assert cost(BAR, "at the front of", place("bar stool", 0.55, 0.5), counter) == 0.0
    far = costs(BAR, "at the front of", place("bar stool", 0.9, 0.5), counter)
    assert math.isclose(far["close to the front"], 1 - math.exp(0.12 - (0.9 - 0.19 - 0.3)), rel_tol=1e-6)
    under = costs(BAR, "at the front of", place("bar stool", 0.4, 0.5), counter)
    assert under["close to the front"] == 0.0 and under["not under the counter"] > 0.0
    past_the_end = costs(BAR, "at the front of", place("bar stool", 0.55, 1.9), counter)
    assert past_the_end["along the front"] > 0.0
