"""`snippet instantiate` end to end: output, determinism, summary, bad input, interruption."""

import json
import subprocess
import sys

import pytest

from app import cli
from snippet.io import read_snippet

ARGS = ["examples/take-orders.json", "--spec", "specs/restaurant.yaml", "--iterations", "300", "--quiet"]


def run(tmp_path, *extra, name="out.json"):
    out = tmp_path / name
    code = cli.main(["instantiate", *ARGS, "-o", str(out), *extra])
    return code, out


def test_writes_a_posed_snippet_and_a_summary(tmp_path, capsys):
    code, out = run(tmp_path, "--report", str(tmp_path / "report.json"))
    assert code == 0
    snippet = read_snippet(out)
    assert snippet.poses is not None and len(snippet.poses) == len(snippet.keyframes) == 4
    assert set(snippet.poses[0]) == {n.id for n in snippet.keyframes[0].nodes}
    text = capsys.readouterr().out
    assert "constraints satisfied:" in text and "collisions (the solver's colliders):" in text and "final cost:" in text
    assert "plausibility: " in text  # the independent check's verdict follows the solver's
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["total"] == len(report["constraints"]) and 0 <= report["satisfied"] <= report["total"]
    assert report["satisfied"] == sum(c["satisfied"] for c in report["constraints"])


def test_same_seed_same_bytes_other_seed_other_poses(tmp_path):
    _, a = run(tmp_path, "--seed", "5", name="a.json")
    _, b = run(tmp_path, "--seed", "5", name="b.json")
    _, c = run(tmp_path, "--seed", "6", name="c.json")
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() != c.read_bytes()


@pytest.mark.parametrize("backend", ["basinhopping", "dual_annealing"])
def test_other_backends_run_from_the_cli(tmp_path, backend):
    out = tmp_path / "o.json"
    code = cli.main(["instantiate", "examples/take-orders.json", "--spec", "specs/restaurant.yaml", "-o", str(out),
                     "--backend", backend, "--iterations", "2", "--quiet", "--stages", "1"])
    assert code == 0 and read_snippet(out).poses is not None


def test_unknown_backend_is_exit_2_with_the_valid_names(tmp_path, capsys):
    code, out = run(tmp_path, "--backend", "annealing")
    assert code == 2 and not out.exists()
    assert "valid: anneal, basinhopping, dual_annealing" in capsys.readouterr().err


def write(tmp_path, data, name="kf.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


def keyframes(frames):
    return {"format": "activity-snippets/snippet", "version": 1, "label": "x", "venue": "restaurant",
            "keyframes": frames}


@pytest.mark.parametrize("frames, expected", [
    ([{"nodes": [{"id": "t", "category": "tabel"}]}],
     "unknown category 'tabel' in venue 'restaurant'; did you mean 'table'?"),
    ([{"nodes": [{"id": "t", "category": "table"}],
       "edges": [{"source": "w", "target": "t", "categories": ["next to"]}]}], "no node 'w' in this keyframe"),
    ([], "the keyframe sequence is empty"),
])
def test_bad_keyframes_are_one_message_and_exit_2(tmp_path, capsys, frames, expected):
    path = write(tmp_path, keyframes(frames))
    out = tmp_path / "o.json"
    code = cli.main(["instantiate", str(path), "--spec", "specs/restaurant.yaml", "-o", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and not out.exists()
    assert expected in err and str(path) in err and "Traceback" not in err


def test_interrupting_a_run_leaves_no_output(tmp_path, monkeypatch):
    import solver.pipeline

    def interrupted(*args, **kwargs):
        kwargs["callback"](solver.backends.Progress("2d", 1, 10, 1.0))
        raise KeyboardInterrupt

    monkeypatch.setattr(solver.pipeline, "instantiate", interrupted)
    code, out = run(tmp_path)
    assert code == 130 and not out.exists() and list(tmp_path.iterdir()) == []


def test_no_traceback_through_a_real_process(tmp_path):
    path = write(tmp_path, keyframes([{"nodes": [{"id": "t", "category": "sofa"}]}]))
    done = subprocess.run([sys.executable, "-m", "app", "instantiate", str(path), "--spec", "specs/restaurant.yaml",
                           "-o", str(tmp_path / "o.json")], capture_output=True, text=True)
    assert done.returncode == 2
    assert "unknown category 'sofa'" in done.stderr and "Traceback" not in done.stderr
