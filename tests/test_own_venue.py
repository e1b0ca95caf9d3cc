"""A new user's own venue through every command that chooses a venue (issue 14): a spec written from
docs/spec-language.md, a small dataset in the format of docs/datasets.md, a model trained on it with
``snippet train``, then ``snippet run --spec``, ``snippet play --spec``, ``snippet generate --spec``,
``snippet eval --spec`` and ``snippet data stats --spec``, as a shipped venue goes through them."""

from __future__ import annotations

import http.client
import json
import math
import random
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli import main
from dsl.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent
LABEL = "check in"
VENUE = "clinic waiting room"

CLINIC = """\
# A clinic's waiting room: a receptionist behind a desk, patients who check in and wait on chairs.
format: activity-snippets/spec
version: 1
venue: clinic waiting room
description: A reception desk and a row of waiting chairs.

room:
  size: [6.0, 5.0]
  center: reception desk

nodes:
  receptionist: {kind: character, roles: [staff]}
  patient: {kind: character, roles: [visitor]}
  reception desk:
    kind: furniture
    roles: [surface]
    footprint: {box: [0.7, 1.6]}
    bands:
      - {name: body, from: 0.0, to: 1.0}
    tops:
      top: {height: 1.0}
  waiting chair:
    kind: furniture
    roles: [seating]
    footprint: {box: [0.5, 0.5]}
    bands:
      - {name: seat, from: 0.0, to: 0.45}
    seat: {height: 0.45}
  clipboard: {kind: item, footprint: {box: [0.3, 0.22]}, bands: [{from: 0.0, to: 0.02}]}

edges:
  on the side of:
    reverse: has at its side
    templates:
      - kind: position
        D: 0.4
        d: dist(u.position, nearest(v.boundary, u.position))
        when: v is furniture
      - kind: orientation
        s: dot(u.forward, -normal(v.boundary, u.position))
        when: u is character and v is furniture
  talk to:
    reverse: talked to by
    when: u is character and v is character
    templates:
      - kind: position
        D: 1.8
        d: dist(u.position, v.position)
      - kind: orientation
        s: dot(u.head_forward, dir(u.head, v.head))
  sit on:
    reverse: sat on by
    when: u is character and v is seating
    templates:
      - kind: attachment
        parent: v
        anchor: seat
  hold:
    reverse: held by
    when: u is character and v is item
    templates:
      - kind: attachment
        parent: u
        anchor: hand
  above:
    reverse: below
    when: u is item and v is surface
    templates:
      - kind: attachment
        parent: v
        anchor: top
        free: true
  standing: {self: true}
  sitting: {self: true}
  walking: {self: true}

rules:
  sides:
    - edges: [on the side of]
      when: u is staff and v is "reception desk"
      side: back
    - edges: [on the side of]
      when: u is visitor and v is "reception desk"
      side: front
"""


def _node(node_id: str, category: str) -> dict:
    return {"id": node_id, "category": category}


def _edge(source: str, target: str, *categories: str) -> dict:
    return {"source": source, "target": target, "categories": list(categories)}


def _check_in(index: int, rng: random.Random) -> dict:
    """One dataset line of the documented format: a patient walks to the desk, talks with the receptionist, takes
    the clipboard and sits down on one of the chairs with it."""
    chairs = [f"chair-{i + 1}" for i in range(rng.choice([1, 2, 3]))]
    nodes = [_node("desk", "reception desk"), *[_node(c, "waiting chair") for c in chairs],
             _node("rita", "receptionist"), _node("board", "clipboard"), _node("pat", "patient")]
    staff = [_edge("rita", "rita", "standing"), _edge("rita", "desk", "on the side of")]
    at_desk = [_edge("pat", "pat", "standing"), _edge("pat", "desk", "on the side of")]
    edges = [
        [_edge("board", "desk", "above"), _edge("pat", "pat", "walking")],
        [_edge("board", "desk", "above"), *at_desk, _edge("pat", "rita", "talk to"), _edge("rita", "pat", "talk to")],
        [_edge("rita", "board", "hold"), *at_desk, _edge("rita", "pat", "talk to")],
        [_edge("pat", "board", "hold"), _edge("pat", "pat", "walking")],
        [_edge("pat", "board", "hold"), _edge("pat", "pat", "sitting"), _edge("pat", rng.choice(chairs), "sit on")],
    ]
    return {"format": "activity-snippets/dataset", "version": 1, "label": LABEL, "venue": VENUE,
            "source": "written by hand", "split": "train" if index < 8 else "validation" if index < 10 else "test",
            "id": f"check-in/{index}", "keyframes": [{"nodes": nodes, "edges": staff + e} for e in edges]}


@pytest.fixture(scope="module")
def clinic(tmp_path_factory):
    """The clinic's spec, its dataset (12 sequences: 8 train, 2 validation, 2 test) and a model trained on it with
    ``snippet train`` on a tiny budget."""
    folder = tmp_path_factory.mktemp("clinic")
    spec = folder / "clinic.yaml"
    spec.write_text(CLINIC, encoding="utf-8")
    data = folder / "check-in.jsonl"
    rng = random.Random(0)
    data.write_text("".join(json.dumps(_check_in(i, rng)) + "\n" for i in range(12)), encoding="utf-8")
    model = folder / "clinic.pt"
    assert main(["train", "--data", str(data), "--out", str(model), "--epochs", "3", "--hidden", "16", "--batch", "4",
                 "--quiet"]) == 0
    return {"spec": spec, "data": data, "model": model, "folder": folder}


def _one_error(capsys) -> str:
    lines = capsys.readouterr().err.splitlines()
    errors = [line for line in lines if line.startswith("error: ")]
    assert len(errors) == 1, lines  # one message (a spec's: its line and a caret under it follow)
    assert not any("Traceback" in line for line in lines)
    return errors[0]


def test_without_spec_the_message_says_to_pass_one(clinic, tmp_path, capsys):
    assert main(["run", "--activity", LABEL, "--model", str(clinic["model"]), "-o", str(tmp_path / "out"),
                 "--quiet"]) == 2
    error = _one_error(capsys)
    assert f"venue {VENUE!r}, which has no shipped spec" in error and "pass --spec" in error
    assert not (tmp_path / "out").exists()


def test_snippet_run_with_the_own_spec_writes_every_file(clinic, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--activity", LABEL, "--model", str(clinic["model"]), "--spec", str(clinic["spec"]),
                 "-o", str(out), "--max-keyframes", "3", "--iterations", "200", "--quiet"]) == 0
    assert f"{LABEL!r} in the {VENUE}" in capsys.readouterr().out
    report = json.loads((out / "report.json").read_text())
    assert report["venue"] == VENUE and report["model"]["venue_of_activity"] == VENUE
    assert report["spec"]["file"] == str(clinic["spec"])
    for name in ("keyframes.json", "snippet.json", "snippet.gif", "snippet.html", "snippet.glb", "keyframes.png"):
        assert (out / name).is_file(), name
    snippet = json.loads((out / "snippet.json").read_text())
    spec = load_spec(clinic["spec"])
    assert snippet["venue"] == VENUE and len(snippet["poses"]) == len(snippet["keyframes"]) >= 1
    for frame, poses in zip(snippet["keyframes"], snippet["poses"], strict=True):
        assert {n["category"] for n in frame["nodes"]} <= set(spec.categories)
        assert set(poses) == {n["id"] for n in frame["nodes"]}  # every instance placed in the clinic
    # the run's keyframes instantiate in the own venue through the single-purpose command as well
    assert main(["instantiate", str(out / "keyframes.json"), "--spec", str(clinic["spec"]), "-o",
                 str(tmp_path / "again.json"), "--iterations", "200", "--quiet"]) == 0
    # snippet check judges the folder with the spec its report names, without --spec
    capsys.readouterr()
    assert main(["check", str(out), "--json"]) in (0, 1)
    assert json.loads(capsys.readouterr().out)["spec"] == str(clinic["spec"])
    # a spec changed since the run is not trusted: the venue has no shipped spec, so that is one message
    changed = tmp_path / "changed.yaml"
    changed.write_text(Path(clinic["spec"]).read_text() + "\n# edited\n")
    report["spec"] = {"file": str(changed), "sha256": "0" * 64}
    (out / "report.json").write_text(json.dumps(report))
    assert main(["check", str(out)]) == 2
    assert "no shipped spec" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["run", "play", "generate"])
def test_a_spec_of_another_venue_is_one_message(clinic, tmp_path, capsys, command):
    argv = [command, "--activity", LABEL, "--model", str(clinic["model"]), "--spec", "specs/kitchen.yaml"]
    argv += ["-o", str(tmp_path / "out")] if command != "play" else []
    assert main(argv) == 2
    error = _one_error(capsys)
    assert "the spec is of venue 'kitchen'" in error and f"learnt {LABEL!r} in venue {VENUE!r}" in error, error
    assert not (tmp_path / "out").exists()


def test_venue_and_spec_together_are_a_usage_error(clinic, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["run", "--activity", LABEL, "--venue", "kitchen", "--spec", str(clinic["spec"]), "-o", "x"])
    assert exit_.value.code == 2 and "not allowed with argument" in capsys.readouterr().err


def test_a_broken_own_spec_is_reported_at_its_place_before_the_model_loads(clinic, tmp_path, capsys):
    broken = tmp_path / "broken.yaml"
    broken.write_text(CLINIC.replace("kind: furniture\n    roles: [seating]", "kind: furnture\n    roles: [seating]"))
    assert main(["run", "--activity", LABEL, "--model", str(tmp_path / "no-such.pt"), "--spec", str(broken),
                 "-o", str(tmp_path / "out")]) == 2
    error = _one_error(capsys)
    line = next(i for i, text in enumerate(broken.read_text().splitlines(), 1) if "furnture" in text)
    assert error.startswith(f"error: {broken}:{line}:") and "did you mean 'furniture'" in error


def test_snippet_play_serves_the_own_venue(clinic):
    process = subprocess.Popen([sys.executable, "-m", "app", "play", "--activity", LABEL, "--model",
                                str(clinic["model"]), "--spec", str(clinic["spec"]), "--port", "0"],
                               cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline()  # printed once the page is served
        match = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert match, (line, process.stderr.read() if process.poll() is not None else "")
        assert f"in the {VENUE}" in line

        def call(method, path, body=None):
            connection = http.client.HTTPConnection("127.0.0.1", int(match.group(1)), timeout=60)
            try:
                data = None if body is None else json.dumps(body).encode()
                connection.request(method, path, body=data,
                                   headers={"Content-Type": "application/json"} if data else {})
                response = connection.getresponse()
                return response.status, json.loads(response.read())
            finally:
                connection.close()

        status, state = call("GET", "/api/state")
        assert status == 200 and state["label"] == LABEL and state["keyframe"] == 1
        spec = load_spec(clinic["spec"])
        assert {n["category"] for n in state["nodes"]} <= set(spec.categories)
        player = next(n for n in state["nodes"] if n["id"] == state["player"])
        assert spec.categories[player["category"]].is_character
        wait = next(a for a in state["actions"] if a["verb"] == "wait")
        status, after = call("POST", "/api/step", {"index": wait["index"]})  # one keyframe in the clinic
        assert status == 200 and after["keyframe"] == 2, after
        assert {n["category"] for n in after["nodes"]} <= set(spec.categories)
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0, err
    assert "Traceback" not in err and "stopped after 2 keyframes" in err
    assert f"spec {clinic['spec']}" in err


def test_snippet_generate_writes_keyframes_the_own_spec_accepts(clinic, tmp_path, capsys):
    out = tmp_path / "generated.json"
    assert main(["generate", "--activity", LABEL, "--model", str(clinic["model"]), "--spec", str(clinic["spec"]),
                 "-o", str(out), "--max-keyframes", "4"]) == 0
    assert f"{clinic['spec']} accepts it" in capsys.readouterr().out
    assert main(["compile", str(clinic["spec"]), "--keyframes", str(out)]) == 0  # the spec compiles it
    assert json.loads(out.read_text())["venue"] == VENUE


def _eval(clinic, tmp_path, *extra) -> dict:
    out = tmp_path / f"eval{len(extra)}.json"
    assert main(["eval", "--model", str(clinic["model"]), "--data", str(clinic["data"]), "--samples", "3",
                 "--max-keyframes", "5", "--json", str(out), *extra]) == 0
    return json.loads(out.read_text())


def test_snippet_eval_judges_validity_with_the_own_spec(clinic, tmp_path, capsys):
    without = _eval(clinic, tmp_path)
    assert without["results"]["model + rules"]["valid_keyframes"] is None  # no shipped spec: n/a
    assert "valid keyframes                   n/a" in capsys.readouterr().out
    report = _eval(clinic, tmp_path, "--spec", str(clinic["spec"]))
    assert report["specs"] == {LABEL: str(clinic["spec"])}
    for column in ("model alone", "model + rules", "Markov", "test data"):
        rate = report["results"][column]["valid_keyframes"]
        assert isinstance(rate, float) and 0 <= rate <= 1 and not math.isnan(rate), (column, rate)
    assert report["results"]["test data"]["valid_keyframes"] == 1.0  # the hand-written data fits its own spec
    assert re.search(r"valid keyframes +\d+\.\d%", capsys.readouterr().out)


def test_snippet_eval_refuses_a_spec_of_a_venue_the_data_lacks(clinic, tmp_path, capsys):
    assert main(["eval", "--model", str(clinic["model"]), "--data", str(clinic["data"]), "--spec",
                 "specs/kitchen.yaml"]) == 2
    assert "the spec is of venue 'kitchen'" in _one_error(capsys)


def test_snippet_data_stats_checks_the_own_spec(clinic, tmp_path, capsys):
    assert main(["data", "stats", str(clinic["data"]), "--spec", str(clinic["spec"])]) == 0
    assert f"every node, edge and status category is in {clinic['spec']}" in capsys.readouterr().out
    lines = clinic["data"].read_text().splitlines()
    bad = tmp_path / "bad.jsonl"
    line = json.loads(lines[3])
    line["keyframes"][2]["edges"][-1]["categories"] = ["talks to"]
    bad.write_text("\n".join([*lines[:3], json.dumps(line), *lines[4:]]) + "\n")
    assert main(["data", "stats", str(bad)]) == 0  # without a spec: no vocabulary to check against
    capsys.readouterr()
    assert main(["data", "stats", str(bad), "--spec", str(clinic["spec"])]) == 2
    error = _one_error(capsys)
    j = len(line["keyframes"][2]["edges"]) - 1
    assert error.startswith(f"error: {bad}:4: $.keyframes[2].edges[{j}] (rita -> pat, 'talks to'): edge category "
                            f"'talks to' is not in the {VENUE}'s spec"), error
    assert "did you mean 'talk to'?" in error
    assert main(["data", "stats", str(clinic["data"]), "--spec", "specs/kitchen.yaml"]) == 2
    assert f"$.venue: {VENUE!r}, and no spec given is of that venue" in _one_error(capsys)
