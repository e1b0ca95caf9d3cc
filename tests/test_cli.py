"""`snippet compile`: every shipped spec, its table and JSON, keyframe instances, and bad input (exit code 2,
file:line:col with a caret, never a traceback) in process and through a real subprocess."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli import main
from constraints.compiler import compile_constraints
from dsl.spec import load_spec
from snippet.io import read_snippet

SPECS = sorted(str(p) for p in Path("specs").glob("*.yaml"))
VENUES = {load_spec(path).venue: path for path in SPECS}
EXAMPLES = sorted(str(p) for p in Path("examples").glob("*.json") if read_snippet(p).venue in VENUES)
POSITION = re.compile(r"^error: (?P<file>[^\n]+?):(?P<line>\d+):(?P<column>\d+): ", re.M)


def run(capsys, *argv):
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


# -- good input ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("path", SPECS)
def test_every_shipped_spec_compiles(capsys, path):
    code, out, err = run(capsys, "compile", path)
    assert code == 0 and err == ""
    spec = load_spec(path)
    assert out.startswith(f"venue {spec.venue!r} ({path}): {len(spec.categories)} node categories")
    header = next(line for line in out.splitlines() if line.startswith("edge category"))
    assert header.split() == ["edge", "category", "template", "kind", "D", "λ", "weight", "met", "within", "distance",
                              "d(u,v)", "/", "suitability", "s(u,v)", "conditions"]
    for edge in spec.edges:
        assert re.search(rf"^{re.escape(edge)}\s", out, re.M), edge


@pytest.mark.parametrize("path", SPECS)
def test_json_output_parses_and_matches_the_spec(capsys, path):
    code, out, _ = run(capsys, "compile", path, "--json")
    assert code == 0
    data = json.loads(out)
    spec = load_spec(path)
    assert data["venue"] == spec.venue and data["spec"] == path
    assert {row["category"] for row in data["categories"]} == set(spec.categories)
    statuses = sum(e.is_self for e in spec.edges.values())
    placed = sum(len(rule.templates) for rule in spec.placement)
    assert len(data["templates"]) == len(spec.templates) + statuses + placed
    for row in data["templates"]:
        assert row["kind"] in ("position", "orientation", "attachment", "status")
        if row["kind"] == "position":
            assert row["distance"] and row["D"] is not None and row["lambda"] >= 1
        if row["kind"] == "orientation":
            assert row["suitability"] and row["D"] is None
    assert set(data["rules"]) == {"sides", "regions", "surfaces", "implicit", "descriptions", "placement", "doors"}
    assert [r["name"] for r in data["rules"]["descriptions"]] == [r.name for r in spec.description_rules]


def test_the_restaurant_table_shows_the_templates(capsys):
    _, out, _ = run(capsys, "compile", "specs/restaurant.yaml")
    line = next(line for line in out.splitlines() if line.startswith("talk to") and re.search(r"\sposition\s", line))
    assert "dist(u.position, v.position)" in line and re.search(r"\s1\.5\s+1\s", line)
    assert "implicit 'just put down': add 'in contact with' when u is character and had(hold) and not has(hold)" \
        in out


@pytest.mark.parametrize("example", EXAMPLES)
def test_keyframes_list_the_instances(capsys, example):
    snippet = read_snippet(example)
    spec_path = VENUES[snippet.venue]
    code, out, err = run(capsys, "compile", spec_path, "--keyframes", example)
    assert code == 0, err
    compiled = compile_constraints(load_spec(spec_path), snippet.keyframes)
    summary = (f"{example}: {compiled.n_frames} keyframes, {len(compiled.instances)} instances, "
               f"{len(compiled.constraints)} constraints in {len(compiled.groups)} groups, "
               f"{len(compiled.attachments)} attachments")
    assert summary in out
    table = out[out.index(summary):].splitlines()
    assert table[1].split() == ["frame", "u", "v", "edge", "template", "kind", "implicit", "rule"]
    rows = table[3:3 + len(compiled.constraints)]
    for c in compiled.constraints:
        assert any(row.split()[:3] == [str(c.frame), c.u, c.v] and c.template in row for row in rows), c

    code, out, _ = run(capsys, "compile", spec_path, "--keyframes", example, "--json")
    data = json.loads(out)
    assert len(data["instances"]) == len(compiled.constraints)
    assert {(i["frame"], i["u"], i["v"], i["edge"], i["template"]) for i in data["instances"]} == {
        (c.frame, c.u, c.v, c.edge, c.template) for c in compiled.constraints}
    assert [(a["frame"], a["child"], a["parent"], a["anchor"]) for a in data["attachments"]] == [
        (a.frame, a.child, a.parent, a.anchor) for a in compiled.attachments]


def test_the_examples_cover_several_venues():
    assert "examples/take-orders.json" in EXAMPLES
    assert len({read_snippet(e).venue for e in EXAMPLES}) >= 2 or len(VENUES) == 1


# -- bad input ----------------------------------------------------------------------------------------------

ORIGINAL = "d: dist(u.position, v.position)\n"


def restaurant() -> str:
    return Path("specs/restaurant.yaml").read_text(encoding="utf-8")


BROKEN = {
    "yaml syntax": lambda t: t.replace("venue: restaurant", "venue: [restaurant"),
    "unknown key": lambda t: t.replace("  belong:\n    reverse: owns", "  belong:\n    revers: owns"),
    "unknown kind": lambda t: t.replace("kind: furniture", "kind: furnitur", 1),
    "unknown category": lambda t: t.replace("when: u is character", "when: u is charactr", 1),
    "parse error": lambda t: t.replace(ORIGINAL, "d: dist(u.position, v.position))\n", 1),
    "unknown function": lambda t: t.replace(ORIGINAL, "d: distance(u.position, v.position)\n", 1),
    "wrong type": lambda t: t.replace("D: 0.3", "D: [0.3]", 1),
    "missing key": lambda t: t.replace("    reverse: owns\n", "", 1),
    "duplicate key": lambda t: t.replace("venue: restaurant\n", "venue: restaurant\nvenue: again\n"),
}


@pytest.mark.parametrize("kind", sorted(BROKEN))
def test_a_broken_spec_gives_a_place_and_a_caret(capsys, tmp_path, kind):
    text = BROKEN[kind](restaurant())
    assert text != restaurant(), kind
    path = tmp_path / "broken.yaml"
    path.write_text(text, encoding="utf-8")
    code, out, err = run(capsys, "compile", str(path))
    assert code == 2 and out == ""
    assert "Traceback" not in err
    match = POSITION.match(err)
    assert match and match["file"] == str(path), err
    line, column = int(match["line"]), int(match["column"])
    shown, caret = err.splitlines()[1:3]
    assert shown == "    " + text.splitlines()[line - 1].expandtabs(1)
    assert caret == "    " + " " * (column - 1) + "^"


def test_a_broken_spec_says_what_would_be_right(capsys, tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text(BROKEN["unknown function"](restaurant()), encoding="utf-8")
    _, _, err = run(capsys, "compile", str(path))
    assert "unknown function 'distance'; did you mean 'dist'" in err
    path.write_text(BROKEN["parse error"](restaurant()), encoding="utf-8")
    _, _, err = run(capsys, "compile", str(path))
    assert "unexpected ')'" in err and "expected" in err


def test_a_missing_spec_file(capsys, tmp_path):
    code, _, err = run(capsys, "compile", str(tmp_path / "none.yaml"))
    assert code == 2 and err == f"error: {tmp_path / 'none.yaml'}: no such spec file\n"


def test_keyframes_for_another_venue(capsys):
    other = next((e for e in EXAMPLES if read_snippet(e).venue != "restaurant"), None)
    if other is None:
        pytest.skip("no example for another venue")
    code, _, err = run(capsys, "compile", "specs/restaurant.yaml", "--keyframes", other)
    assert code == 2
    assert err.startswith(f"error: {other}: $.venue: the keyframes are for venue ")


def test_keyframes_that_do_not_fit_the_spec(capsys, tmp_path):
    data = json.loads(Path("examples/take-orders.json").read_text())
    data["keyframes"][1]["nodes"][2]["category"] = "armchair"
    path = tmp_path / "orders.json"
    path.write_text(json.dumps(data))
    code, _, err = run(capsys, "compile", "specs/restaurant.yaml", "--keyframes", str(path))
    assert code == 2
    assert err.startswith(f"error: {path}: $.keyframes[1].nodes[2]: node 'chair2': unknown category 'armchair'")


def test_a_broken_keyframe_file(capsys, tmp_path):
    path = tmp_path / "orders.json"
    path.write_text('{"format": "activity-snippets/snippet",\n "version": 1,,}')
    code, _, err = run(capsys, "compile", "specs/restaurant.yaml", "--keyframes", str(path))
    assert code == 2 and err.startswith(f"error: {path}:2:15: not valid JSON")


def test_usage_errors_exit_with_2(capsys):
    with pytest.raises(SystemExit) as info:
        main(["compile"])
    assert info.value.code == 2
    assert "the following arguments are required: spec" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["compile", "specs/restaurant.yaml", "--jsn"])
    assert info.value.code == 2


# -- a real process: no traceback ever reaches the user ------------------------------------------------------


def snippet_command() -> list[str]:
    script = Path(sys.executable).parent / "snippet"
    return [str(script)] if script.exists() else [sys.executable, "-m", "app"]


def run_process(*argv):
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    return subprocess.run([*snippet_command(), *argv], capture_output=True, text=True, timeout=120, env=env)


def test_the_console_script_compiles_a_spec():
    result = run_process("compile", "specs/restaurant.yaml", "--json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["venue"] == "restaurant"


@pytest.mark.parametrize("kind", ["yaml syntax", "unknown category", "parse error"])
def test_a_broken_spec_in_a_real_process(tmp_path, kind):
    path = tmp_path / "broken.yaml"
    path.write_text(BROKEN[kind](restaurant()), encoding="utf-8")
    result = run_process("compile", str(path))
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and result.stdout == ""
    assert POSITION.match(result.stderr), result.stderr
    assert result.stderr.splitlines()[2].strip() == "^"


def test_python_dash_m_app_reports_bad_keyframes_without_a_traceback(tmp_path):
    # `python -m app` is the command line without the console script (the ground package `snippet` cannot
    # import the application that sits on it)
    path = tmp_path / "orders.json"
    path.write_text("{}")
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    result = subprocess.run([sys.executable, "-m", "app", "compile", "specs/restaurant.yaml", "--keyframes",
                             str(path)], capture_output=True, text=True, timeout=120, env=env)
    assert result.returncode == 2
    assert result.stderr == (f"error: {path}: $: 'format' is required: it must be "
                             "'activity-snippets/snippet'\n")
