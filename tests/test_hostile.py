"""Hostile input, faults and load (issue 19): every command and file type, tried as a new user and an attacker would.

Each case of :data:`CASES` runs ``snippet`` in-process, with the bug handler on (``SNIPPET_TRACEBACK`` unset): it
must end in exit code 2 with one message naming the problem, no traceback, and the test folder, inputs and all,
exactly as it was (nothing written, nothing lost). The hypothesis tests throw generated files of each format at
its reader: each returns or raises the user error of that format, never anything else. The play server is loaded
with 200 concurrent requests on 127.0.0.1. The long versions carry the ``fuzz`` marker (``make fuzz``).
"""

from __future__ import annotations

import contextlib
import copy
import errno
import hashlib
import http.client
import io
import json
import os
import re
import socket
import stat
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.cli import main
from snippet import guard
from snippet.errors import UserError

ROOT = Path(__file__).resolve().parent.parent
RESTAURANT = ROOT / "specs" / "restaurant.yaml"
POSED = ROOT / "tests" / "data" / "restaurant-walk.json"
KEYFRAMES = ROOT / "examples" / "take-orders.json"


# -- the harness ---------------------------------------------------------------------------------------------------


def snapshot(folder: Path) -> dict:
    """Every entry under ``folder`` (symlinks not followed): a file's hash, a link's target, another's type."""
    out = {}
    for path in sorted(folder.rglob("*")):
        info = path.lstat()
        if stat.S_ISLNK(info.st_mode):
            out[str(path)] = ("link", os.readlink(path))
        elif stat.S_ISREG(info.st_mode):
            out[str(path)] = ("file", hashlib.sha256(path.read_bytes()).hexdigest())
        else:
            out[str(path)] = ("dir" if stat.S_ISDIR(info.st_mode) else "other", stat.S_IFMT(info.st_mode))
    return out


def run_cli(argv: list[str]) -> tuple[int, str]:
    """``snippet ARGV`` in-process: (exit code, stderr); argparse's usage errors are exit codes too."""
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = main(argv)
        except SystemExit as usage:
            code = usage.code
    return code, err.getvalue()


@pytest.fixture
def hostile(monkeypatch, tmp_path):
    """The bug handler on, its log in the test folder's sibling (so a bug is exit 70, not a traceback)."""
    monkeypatch.delenv("SNIPPET_TRACEBACK", raising=False)
    logs = tmp_path.parent / f"{tmp_path.name}-logs"
    monkeypatch.setenv("SNIPPET_LOG_DIR", str(logs))
    return logs


def refused(tmp_path: Path, argv: list[str], expected: str) -> str:
    """Run ``argv``: exit 2, ``expected`` in the one error line, no traceback, ``tmp_path`` untouched."""
    before = snapshot(tmp_path)
    devnull = os.stat(os.devnull)
    code, err = run_cli(argv)
    assert code == 2, err
    assert "Traceback" not in err and "a bug in snippet" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    message = lines[-1] if not err.startswith("error: ") else lines[0]
    assert message.startswith(("error: ", "snippet ")), err
    assert expected in err, err
    assert snapshot(tmp_path) == before, "a file was written, changed or lost"
    after = os.stat(os.devnull)
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == devnull.st_rdev, "/dev/null was replaced"
    return err


# -- hostile files -------------------------------------------------------------------------------------------------


def restaurant_with(old: str, new: str):
    def make(tmp: Path) -> str:
        path = tmp / "venue.yaml"
        path.write_text(RESTAURANT.read_text(encoding="utf-8").replace(old, new, 1), encoding="utf-8")
        return str(path)
    return make


def text_file(name: str, text: str):
    def make(tmp: Path) -> str:
        (tmp / name).write_text(text, encoding="utf-8")
        return str(tmp / name)
    return make


def link_to(name: str, target: str):
    def make(tmp: Path) -> str:
        (tmp / name).symlink_to(target)
        return str(tmp / name)
    return make


def fifo(name: str):
    def make(tmp: Path) -> str:
        os.mkfifo(tmp / name)
        return str(tmp / name)
    return make


def folder(name: str):
    def make(tmp: Path) -> str:
        (tmp / name).mkdir()
        return str(tmp / name)
    return make


def sparse(name: str, size: int):
    def make(tmp: Path) -> str:
        with open(tmp / name, "wb") as handle:
            handle.truncate(size)
        return str(tmp / name)
    return make


DEEP = "[" * 100_000 + "]" * 100_000
NESTED = "[" * 10_000 + "]" * 10_000  # deep, and within the size limits of a state string and a request body
BIG = "9" * 5000


def snippet_json(mutate, source: Path = KEYFRAMES, name: str = "snippet.json"):
    """A copy of ``source`` changed by ``mutate(data)``; ``mutate`` may return text to write instead."""
    def make(tmp: Path) -> str:
        data = json.loads(source.read_text(encoding="utf-8"))
        text = mutate(data)
        (tmp / name).write_text(text if isinstance(text, str) else json.dumps(data), encoding="utf-8")
        return str(tmp / name)
    return make


def _first_pose(data) -> dict:
    return next(iter(data["poses"][0].values()))


def _set_first_x(value):
    def mutate(data):
        _first_pose(data)["position"][0] = "__X__"
        return json.dumps(data).replace('"__X__"', value)
    return mutate


def _crowd(n: int):
    def mutate(data):
        data["keyframes"] = [{"nodes": [{"id": f"n{i}", "category": "chair"} for i in range(n)], "edges": []}]
    return mutate


def _many_keyframes(data):
    data["keyframes"] = [{"nodes": [{"id": "t", "category": "table"}], "edges": []}] * 201


def _newline_id(data):
    data["keyframes"][0]["nodes"][0]["id"] = "a\nb"


def dataset_line(text: str):
    return text_file("data.jsonl", text + "\n")


def long_name(tmp: Path) -> str:
    return str(tmp / ("x" * 300 + ".json"))


def under_a_file(tmp: Path) -> str:
    (tmp / "plain.txt").write_text("mine")
    return str(tmp / "plain.txt" / "out.json")


def users_folder(tmp: Path) -> str:
    (tmp / "out").mkdir()
    (tmp / "out" / "thesis.tex").write_text("\\documentclass{article} four years of work")
    return str(tmp / "out")


def ours_with(change):
    """A folder snippet wrote (its manifest lists it), then changed by ``change(folder)``."""
    def make(tmp: Path) -> str:
        out = tmp / "out"
        guard.write_folder({"keyframes.png": b"png", "snippet.gif": b"gif"}, out)
        change(out)
        return str(out)
    return make


def _add_notes(out: Path) -> None:
    (out / "notes.txt").write_text("mine")


def _edit_gif(out: Path) -> None:
    (out / "snippet.gif").write_bytes(b"my edited gif")


def checkpoint_with(change):
    """A copy of the tiny model's checkpoint with ``change(data)`` applied to its plain data."""
    def make(tmp: Path, model: Path) -> str:
        import torch

        data = torch.load(model, map_location="cpu", weights_only=True)
        change(data)
        torch.save(data, tmp / "crafted.pt")
        return str(tmp / "crafted.pt")
    return make


def _config(**values):
    def change(data):
        data["config"].update(values)
    return change


def _poison(data):
    import torch

    name = next(iter(data["state_dict"]))
    data["state_dict"][name] = torch.full_like(data["state_dict"][name], float("inf"))


def _vocabulary(data):
    data["vocabulary"]["node_categories"] = [f"c{i}" for i in range(20_000)]


# (id, argv builder, expected text). A builder is argv with callables for files made in the test folder:
# callable(tmp) or, named "model", callable(tmp, tiny model path).
CASES = [
    # specs
    ("spec-dev-zero", ["compile", link_to("venue.yaml", "/dev/zero")], "not a regular file (a character device)"),
    ("spec-fifo", ["compile", fifo("venue.yaml")], "not a regular file (a named pipe)"),
    ("spec-folder", ["compile", folder("venue.yaml")], "cannot read the spec"),
    ("spec-too-big", ["compile", sparse("venue.yaml", 5 * 1024 * 1024)], "bytes this file may hold"),
    ("spec-binary", ["compile", sparse("venue.yaml", 100)], "invalid YAML"),
    ("spec-long-int", ["compile", restaurant_with("size: [8.0, 6.0]", f"size: [8.0, {BIG}]")], "is too large"),
    ("spec-deep", ["compile", text_file("venue.yaml", "a: " + DEEP)], "nested more deeply than"),
    ("spec-inf", ["compile", restaurant_with("size: [8.0, 6.0]", "size: [8.0, .inf]")], "numbers must be finite"),
    ("spec-nan", ["compile", restaurant_with("size: [8.0, 6.0]", "size: [.nan, 6.0]")], "numbers must be finite"),
    ("spec-1e308", ["compile", restaurant_with("size: [8.0, 6.0]", "size: [8.0, 1.0e+308]")], "is beyond"),
    ("spec-missing", ["compile", "/nonexistent/venue.yaml"], "no such spec file"),
    # keyframe files
    ("keyframes-deep", ["compile", str(RESTAURANT), "--keyframes", text_file("k.json", DEEP)],
     "nested more deeply than 64 levels"),
    ("keyframes-long-int", ["compile", str(RESTAURANT), "--keyframes",
                            snippet_json(lambda d: json.dumps(d).replace('"version": 1', f'"version": {BIG}'))],
     "an integer of 5000 digits"),
    ("keyframes-nan", ["compile", str(RESTAURANT), "--keyframes",
                       snippet_json(lambda d: json.dumps(d).replace('"version": 1', '"version": NaN'))],
     "NaN is not a number"),
    ("keyframes-1000-instances", ["compile", str(RESTAURANT), "--keyframes", snippet_json(_crowd(1000))],
     "1000 instances; a keyframe holds at most 100"),
    ("keyframes-201", ["compile", str(RESTAURANT), "--keyframes", snippet_json(_many_keyframes)],
     "a file holds at most 200"),
    ("keyframes-newline-id", ["compile", str(RESTAURANT), "--keyframes", snippet_json(_newline_id)],
     "$.keyframes[0].nodes[0].id"),
    ("keyframes-dev-zero", ["compile", str(RESTAURANT), "--keyframes", link_to("k.json", "/dev/zero")],
     "not a regular file"),
    ("keyframes-too-big", ["compile", str(RESTAURANT), "--keyframes", sparse("k.json", 65 * 1024 * 1024)],
     "bytes this file may hold"),
    ("instantiate-deep", ["instantiate", text_file("k.json", DEEP), "--spec", str(RESTAURANT), "-o", "OUT"],
     "nested more deeply"),
    ("instantiate-1000", ["instantiate", snippet_json(_crowd(1000)), "--spec", str(RESTAURANT), "-o", "OUT"],
     "a keyframe holds at most 100"),
    ("instantiate-long-int", ["instantiate", text_file("k.json", "[" + BIG + "]"), "--spec", str(RESTAURANT),
                              "-o", "OUT"], "an integer of 5000 digits"),
    # outputs of one file
    ("instantiate-dev-null", ["instantiate", str(KEYFRAMES), "--spec", str(RESTAURANT), "-o", os.devnull],
     "is a character device, not a file; refusing to replace it"),
    ("instantiate-fifo", ["instantiate", str(KEYFRAMES), "--spec", str(RESTAURANT), "-o", fifo("out.json")],
     "is a named pipe, not a file"),
    ("instantiate-folder", ["instantiate", str(KEYFRAMES), "--spec", str(RESTAURANT), "-o", folder("out")],
     "is a folder"),
    ("instantiate-long-name", ["instantiate", str(KEYFRAMES), "--spec", str(RESTAURANT), "-o", long_name],
     "bytes long; at most"),
    ("instantiate-under-a-file", ["instantiate", str(KEYFRAMES), "--spec", str(RESTAURANT), "-o", under_a_file],
     "is not a folder"),
    ("instantiate-read-only-place", ["instantiate", str(KEYFRAMES), "--spec", str(RESTAURANT), "-o",
                                     "/proc/snippet-out.json"], "cannot write in /proc"),
    ("instantiate-report-dev-null", ["instantiate", str(KEYFRAMES), "--spec", str(RESTAURANT), "-o", "OUT",
                                     "--report", os.devnull], "refusing to replace it"),
    ("instantiate-seed-negative", ["instantiate", str(KEYFRAMES), "--spec", str(RESTAURANT), "-o", "OUT",
                                   "--seed", "-1"], "a seed is 0 to 4294967295"),
    ("instantiate-seed-2^70", ["instantiate", str(KEYFRAMES), "--spec", str(RESTAURANT), "-o", "OUT",
                               "--seed", str(2**70)], "a seed is 0 to 4294967295"),
    ("instantiate-iterations", ["instantiate", str(KEYFRAMES), "--spec", str(RESTAURANT), "-o", "OUT",
                                "--iterations", str(10**12)], "must be at most 10,000,000"),
    ("export-dev-null", ["export", str(POSED), "-o", os.devnull], "refusing to replace it"),
    # poses
    ("view-infinity", ["view", snippet_json(_set_first_x("Infinity"), POSED), "-o", "OUT"], "Infinity is not a number"),
    ("view-nan", ["view", snippet_json(_set_first_x("NaN"), POSED), "-o", "OUT"], "NaN is not a number"),
    ("view-1e308", ["view", snippet_json(_set_first_x("1e308"), POSED), "-o", "OUT"], "greater than the maximum"),
    ("view-1e999", ["view", snippet_json(_set_first_x("1e999"), POSED), "-o", "OUT"], "too large to be finite"),
    ("export-far-away", ["export", snippet_json(_set_first_x("999999"), POSED), "-o", "OUT"],
     "lies far outside the"),
    ("render-far-away", ["render", snippet_json(_set_first_x("999999"), POSED), "-o", "OUT"],
     "lies far outside the"),
    ("check-far-away", ["check", snippet_json(_set_first_x("999999"), POSED)], "lies far outside the"),
    ("render-newline-id", ["render", snippet_json(_newline_id, POSED), "-o", "OUT"], "does not match"),
    # folder outputs and --force
    ("render-force-users-folder", ["render", str(POSED), "-o", users_folder, "--force"],
     "not a folder snippet wrote"),
    ("render-force-extra-file", ["render", str(POSED), "-o", ours_with(_add_notes), "--force"],
     "holds 'notes.txt', which snippet did not write"),
    ("render-force-changed-file", ["render", str(POSED), "-o", ours_with(_edit_gif), "--force"],
     "'snippet.gif' changed since snippet wrote it"),
    ("render-over-a-file", ["render", str(POSED), "-o", text_file("out", "mine"), "--force"],
     "exists and is not a folder"),
    ("render-folder-exists", ["render", str(POSED), "-o", users_folder], "exists; pass --force"),
    ("run-force-users-folder", ["run", "--activity", "serve food", "-o", users_folder, "--force"],
     "not a folder snippet wrote"),
    ("run-dev-null", ["run", "--activity", "serve food", "-o", os.devnull, "--force"], "exists and is not a folder"),
    ("run-long-name", ["run", "--activity", "serve food", "-o", long_name], "bytes long; at most"),
    ("run-seed-negative", ["run", "--activity", "serve food", "-o", "OUT", "--seed", "-1"], "a seed is 0 to"),
    ("run-max-keyframes", ["run", "--activity", "serve food", "-o", "OUT", "--max-keyframes", "1000000"],
     "must be at most 200"),
    ("run-iterations-text", ["run", "--activity", "serve food", "-o", "OUT", "--iterations", "many"],
     "expected a whole number"),
    # check's options
    ("check-tolerance-nan", ["check", str(POSED), "--tolerance", "nan"], "must be at least 0 and at most 10"),
    ("check-tolerance-inf", ["check", str(POSED), "--tolerance", "inf"], "must be at least 0 and at most 10"),
    ("check-limit-0", ["check", str(POSED), "--limit", "0"], "must be at least 1"),
    # datasets
    ("stats-deep", ["data", "stats", dataset_line(DEEP)], "data.jsonl:1:65: nested more deeply than 64 levels"),
    ("stats-long-int", ["data", "stats", dataset_line('{"version": ' + BIG + "}")], "an integer of 5000 digits"),
    ("stats-nan", ["data", "stats", dataset_line('{"version": NaN}')], "NaN is not a number"),
    ("stats-dev-zero", ["data", "stats", link_to("data.jsonl", "/dev/zero")], "not a regular file"),
    ("stats-fifo", ["data", "stats", fifo("data.jsonl")], "not a regular file (a named pipe)"),
    ("moma-deep", ["data", "moma", text_file("anns.json", DEEP), "-o", "OUT"], "nested more deeply"),
    ("moma-long-int", ["data", "moma", text_file("anns.json", "[" + BIG + "]"), "-o", "OUT"],
     "an integer of 5000 digits"),
    ("moma-dev-null-out", ["data", "moma", str(ROOT / "tests" / "data" / "moma-v1.json"), "-o", os.devnull],
     "refusing to replace it"),
    ("synthetic-dev-null", ["data", "synthetic", "--venue", "restaurant", "-o", os.devnull],
     "refusing to replace it"),
    ("synthetic-sequences", ["data", "synthetic", "--venue", "restaurant", "-o", "OUT", "--sequences", str(10**9)],
     "must be at most 100,000"),
    ("overcooked-fifo-trials", ["data", "overcooked", "--trials", "TRIALS", "-o", "OUT"],
     "no clean_train_trials.pickle"),
    # training
    ("train-lr-inf", ["train", "--data", "DATA", "--out", "OUT", "--lr", "inf"], "argument --lr: must be above 0"),
    ("train-lr-nan", ["train", "--data", "DATA", "--out", "OUT", "--lr", "nan"], "argument --lr: must be above 0"),
    ("train-lr-0", ["train", "--data", "DATA", "--out", "OUT", "--lr", "0"], "argument --lr: must be above 0"),
    ("train-hidden", ["train", "--data", "DATA", "--out", "OUT", "--hidden", "100000"], "must be at most 1,024"),
    ("train-rounds", ["train", "--data", "DATA", "--out", "OUT", "--rounds", str(10**9)], "must be at most 16"),
    ("train-out-dev-null", ["train", "--data", "DATA", "--out", os.devnull], "refusing to replace it"),
    ("train-data-deep", ["train", "--data", dataset_line(DEEP), "--out", "OUT"], "nested more deeply"),
    # generation and checkpoints
    ("generate-temperature-tiny", ["generate", "--activity", "serve food", "-o", "OUT", "--temperature", "1e-300"],
     "argument --temperature: must be at least 0.01"),
    ("generate-hidden-100000", ["generate", "--activity", "serve food", "-o", "OUT", "--model",
                                checkpoint_with(_config(hidden=100_000))], "hidden must be a whole number 1 to 1024"),
    ("generate-rounds-10^9", ["generate", "--activity", "serve food", "-o", "OUT", "--model",
                              checkpoint_with(_config(rounds=10**9))], "rounds must be a whole number 1 to 16"),
    ("generate-rounds-text", ["generate", "--activity", "serve food", "-o", "OUT", "--model",
                              checkpoint_with(_config(rounds="3"))], "rounds must be a whole number"),
    ("generate-non-finite-weights", ["generate", "--activity", "serve food", "-o", "OUT", "--model",
                                     checkpoint_with(_poison)], "holds NaN or infinite values"),
    ("generate-huge-vocabulary", ["generate", "--activity", "serve food", "-o", "OUT", "--model",
                                  checkpoint_with(_vocabulary)], "at most 10000"),
    ("generate-model-fifo", ["generate", "--activity", "serve food", "-o", "OUT", "--model", fifo("m.pt")],
     "not a regular file"),
    ("generate-model-dev-zero", ["generate", "--activity", "serve food", "-o", "OUT", "--model",
                                 link_to("m.pt", "/dev/zero")], "not a regular file"),
    ("eval-samples", ["eval", "--data", "DATA", "--samples", str(10**9)], "must be at most 10,000"),
    ("eval-json-dev-null", ["eval", "--data", "DATA", "--json", os.devnull], "refusing to replace it"),
    ("play-seed-negative", ["play", "--activity", "cook onion soup", "--seed", "-1"], "a seed is 0 to"),
    ("play-port", ["play", "--activity", "cook onion soup", "--port", "70000"], "a port is 0 to 65535"),
]


def _build(argv, tmp: Path, model: Path | None) -> list[str]:
    out = []
    for part in argv:
        if callable(part):
            out.append(part(tmp, model) if part.__code__.co_argcount == 2 else part(tmp))
        elif part == "OUT":
            out.append(str(tmp / "new-output"))
        elif part == "DATA":
            out.append(str(tmp / "data.jsonl")) if (tmp / "data.jsonl").exists() else out.append(str(DATASET))
        elif part == "TRIALS":
            (tmp / "trials").mkdir()
            os.mkfifo(tmp / "trials" / "clean_train_trials.pickle")
            (tmp / "trials" / "clean_test_trials.pickle").write_bytes(b"")
            out.append(str(tmp / "trials"))
        else:
            out.append(part)
    return out


DATASET = ROOT / "tests" / "data" / "moma-v1.json"  # any existing file: these runs stop before reading it


@pytest.mark.parametrize("argv, expected", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_a_hostile_input_is_one_message_exit_2_and_nothing_written(argv, expected, tmp_path, hostile, request):
    model = request.getfixturevalue("tiny_model_path") if any(
        callable(p) and p.__code__.co_argcount == 2 for p in argv) else None
    refused(tmp_path, _build(argv, tmp_path, model), expected)
    assert not hostile.exists(), "the bug handler logged a crash"


def test_there_are_at_least_sixty_hostile_cases():
    assert len(CASES) >= 60 and len({c[0] for c in CASES}) == len(CASES)


# -- faults --------------------------------------------------------------------------------------------------------


def _full_disk(monkeypatch):
    real = os.fdopen

    class Full:
        def __init__(self, handle):
            self.handle = handle

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.handle.close()

        def write(self, data):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(guard.os, "fdopen", lambda fd, mode: Full(real(fd, mode)))


def test_a_full_disk_is_one_message_and_the_old_output_stays(tmp_path, hostile, monkeypatch):
    out = tmp_path / "data.jsonl"
    out.write_text("the old dataset\n")
    _full_disk(monkeypatch)
    err = refused(tmp_path, ["data", "synthetic", "--venue", "restaurant", "--sequences", "1", "-o", str(out)],
                  "No space left on device")
    assert "the old file (if any) is as it was" in err


def test_a_full_disk_in_a_folder_output_leaves_no_half_folder(tmp_path, hostile, monkeypatch):
    def full(self, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Path, "write_bytes", full)
    refused(tmp_path, ["render", str(POSED), "-o", str(tmp_path / "pictures"), "--no-gif"], "No space left on device")


def test_training_that_goes_non_finite_stops_and_writes_no_checkpoint(tmp_path, tiny_dataset, hostile,
                                                                      monkeypatch):
    import torch

    from generator import training

    real = training.transition_nll
    monkeypatch.setattr(training, "transition_nll", lambda model, encoded: real(model, encoded) * torch.nan)
    out = tmp_path / "model.pt"
    refused(tmp_path, ["train", "--data", str(tiny_dataset), "--out", str(out), "--epochs", "1", "--hidden", "8",
                       "--quiet"], "training stopped: the training loss is nan")
    assert not out.exists()


def test_an_unforeseen_error_is_one_line_saying_it_is_a_bug_with_the_traceback_logged(tmp_path, hostile,
                                                                                      monkeypatch):
    from app import commands

    def broken(args):
        raise ZeroDivisionError("something no check foresaw")

    monkeypatch.setattr(commands, "compile_spec", broken)
    code, err = run_cli(["compile", str(RESTAURANT)])
    assert code == 70 and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("error: a bug in snippet, not in your input (ZeroDivisionError: something no check")
    logs = list(hostile.iterdir())
    assert len(logs) == 1 and logs[0].name in err
    text = logs[0].read_text()
    assert "Traceback (most recent call last)" in text and "something no check foresaw" in text
    assert "snippet compile" in text.splitlines()[0]


def test_the_traceback_can_be_turned_back_on(monkeypatch):
    from app import commands

    monkeypatch.setenv("SNIPPET_TRACEBACK", "1")
    monkeypatch.setattr(commands, "compile_spec", lambda args: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        main(["compile", str(RESTAURANT)])


def test_force_replaces_a_folder_snippet_wrote(tmp_path):
    out = tmp_path / "out"
    guard.write_folder({"a.txt": b"one"}, out)
    guard.write_folder({"b.txt": b"two"}, out, force=True)
    assert sorted(p.name for p in out.iterdir()) == [guard.MANIFEST, "b.txt"]
    manifest = json.loads((out / guard.MANIFEST).read_text())
    assert manifest["files"] == {"b.txt": hashlib.sha256(b"two").hexdigest()}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging or retired folder left


def test_overcooked_states_that_crashed_are_one_message():
    from generator.data.overcooked import parse_state
    from generator.errors import SourceError

    players = [{"position": [1, 1], "orientation": [0, 1]}] * 2
    for state, expected in ((json.dumps({"players": players, "objects": [0]}), "unknown object 0"),
                            (NESTED, "nested too deeply"),
                            (json.dumps({"players": players, "objects": 7}), "objects is not a list"),
                            ("{" * 200_000, "characters (at most")):
        with pytest.raises(SourceError, match=re.escape(expected)):
            parse_state(state, "trial 1, step 2")


# -- generated files, one format each ------------------------------------------------------------------------------

JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=20)
KEYS_OF_A_SNIPPET = ("format", "version", "label", "venue", "keyframes", "poses", "nodes", "edges", "id", "category",
                     "source", "target", "categories", "position", "body", "head", "orientation", "fixed")


def _mutations(base: dict):
    """``base`` with one value somewhere replaced by generated JSON (a key the format knows, or any)."""
    def paths(value, prefix=()):
        yield prefix
        if isinstance(value, dict):
            for key, item in value.items():
                yield from paths(item, (*prefix, key))
        elif isinstance(value, list):
            for i, item in enumerate(value[:3]):
                yield from paths(item, (*prefix, i))

    every = list(paths(base))

    @st.composite
    def mutate(draw):
        data = copy.deepcopy(base)
        path = draw(st.sampled_from(every))
        value = draw(JSON | st.sampled_from(KEYS_OF_A_SNIPPET))
        if not path:
            return value
        target = data
        for part in path[:-1]:
            target = target[part]
        if draw(st.booleans()) and isinstance(target, dict):
            target[draw(st.sampled_from(KEYS_OF_A_SNIPPET))] = value
        else:
            target[path[-1]] = value
        return data
    return mutate()


def _text(data) -> str:
    return json.dumps(data, allow_nan=True)


def _reads_or_refuses(read, text: str | bytes, path: Path) -> None:
    path.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8", "surrogatepass"))
    try:
        read(path)
    except UserError:
        pass


FUZZ = settings(max_examples=400, deadline=None, suppress_health_check=list(HealthCheck))
QUICK = settings(max_examples=15, deadline=None, suppress_health_check=list(HealthCheck))


def _snippet_reader(path):
    from snippet.io import read_snippet

    return read_snippet(path)


def _dataset_reader(path):
    from generator.dataset import read_dataset

    return read_dataset(path)


def _scene_reader(path):
    from app.scene import read_scene
    from dsl.spec import load_spec

    return read_scene(path, load_spec(RESTAURANT))


def _spec_reader(path):
    from dsl.spec import load_spec

    return load_spec(path)


def _moma_reader(path):
    from generator.data.moma import load_annotations

    return load_annotations(path)


_POSED = json.loads(POSED.read_text(encoding="utf-8"))
_SCENE = json.loads((ROOT / "examples" / "scenes" / "restaurant-corner.json").read_text(encoding="utf-8"))
_LINE = None


def _dataset_base() -> dict:
    global _LINE
    if _LINE is None:
        from generator.data.synthetic import simulate
        from generator.dataset import sequence_to_dict

        _LINE = sequence_to_dict(simulate("restaurant", sequences=1, seed=0)[0])
    return _LINE


def _formats(speed):
    @speed
    @given(data=_mutations(_POSED))
    def snippet_file(tmp_path_factory, data):
        _reads_or_refuses(_snippet_reader, _text(data), tmp_path_factory.mktemp("f") / "s.json")

    @speed
    @given(data=st.data())
    def dataset_file(tmp_path_factory, data):
        line = data.draw(_mutations(_dataset_base()))
        _reads_or_refuses(_dataset_reader, _text(line) + "\n", tmp_path_factory.mktemp("f") / "d.jsonl")

    @speed
    @given(data=_mutations(_SCENE))
    def scene_file(tmp_path_factory, data):
        _reads_or_refuses(_scene_reader, _text(data), tmp_path_factory.mktemp("f") / "room.json")

    @speed
    @given(data=st.data())
    def spec_file(tmp_path_factory, data):
        lines = RESTAURANT.read_text(encoding="utf-8").splitlines()
        k = data.draw(st.integers(0, len(lines) - 1))
        lines[k] = data.draw(st.sampled_from(["", "  ", "- ", ": ", "[", "{", "&a *a", "!!python/object:os.system",
                                              "size: [1e400, 1]", "x: " + "9" * 60, "? [a]", "\t"]) | st.text())
        _reads_or_refuses(_spec_reader, "\n".join(lines), tmp_path_factory.mktemp("f") / "v.yaml")

    @speed
    @given(data=st.binary(max_size=300) | JSON.map(_text))
    def moma_file(tmp_path_factory, data):
        _reads_or_refuses(_moma_reader, data, tmp_path_factory.mktemp("f") / "anns.json")

    @speed
    @given(data=JSON | st.text(max_size=40))
    def overcooked_state(data):
        from generator.data.overcooked import parse_state
        from generator.errors import SourceError

        try:
            parse_state(data if isinstance(data, str) else json.dumps(data, allow_nan=True), "state")
        except SourceError:
            pass

    @speed
    @given(data=st.binary(max_size=2000))
    def checkpoint_file(tmp_path_factory, data):
        from generator.checkpoint import load_model

        _reads_or_refuses(load_model, b"PK\x03\x04" + data if data[:1] == b"P" else data,
                          tmp_path_factory.mktemp("f") / "m.pt")

    return [snippet_file, dataset_file, scene_file, spec_file, moma_file, overcooked_state, checkpoint_file]


@pytest.mark.parametrize("check", _formats(QUICK), ids=lambda f: f.__name__)
def test_generated_files_are_read_or_refused_with_a_user_error(check, request):
    args = {"tmp_path_factory": request.getfixturevalue("tmp_path_factory")} if "tmp_path_factory" in \
        check.hypothesis.inner_test.__code__.co_varnames else {}
    check(**args)


@pytest.mark.fuzz
@pytest.mark.parametrize("check", _formats(FUZZ), ids=lambda f: f.__name__)
def test_many_generated_files_are_read_or_refused_with_a_user_error(check, request):
    args = {"tmp_path_factory": request.getfixturevalue("tmp_path_factory")} if "tmp_path_factory" in \
        check.hypothesis.inner_test.__code__.co_varnames else {}
    check(**args)


# -- the play server -----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def play_server():
    from app.interactive.play import PlayServer
    from app.interactive.session import Session
    from dsl.spec import load_spec
    from generator.checkpoint import load_model

    session = Session(load_model(ROOT / "generator" / "models" / "kitchen.pt"), load_spec(ROOT / "specs" /
                                                                                          "kitchen.yaml"),
                      "cook onion soup", seed=0)
    server = PlayServer(session)
    threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True).start()
    yield server
    server.shutdown()
    server.server_close()


def http_request(server, method: str, path: str, body: bytes | None = None, headers=None) -> tuple[int, bytes]:
    connection = http.client.HTTPConnection(*server.server_address[:2], timeout=30)
    try:
        connection.request(method, path, body=body, headers={"Content-Type": "application/json", **(headers or {})})
        response = connection.getresponse()
        return response.status, response.read()
    finally:
        connection.close()


def load(server, clients: int) -> dict:
    """``clients`` concurrent GET /api/state, each on its own connection: latencies (s) and errors."""
    start = threading.Barrier(clients)

    def one(_):
        start.wait()
        began = time.perf_counter()
        try:
            status, _ = http_request(server, "GET", "/api/state")
        except OSError as error:  # a reset, a refused connection
            return None, type(error).__name__
        return time.perf_counter() - began, None if status == 200 else f"HTTP {status}"

    with ThreadPoolExecutor(max_workers=clients) as pool:
        results = list(pool.map(one, range(clients)))
    latencies = sorted(t for t, e in results if e is None)
    errors = [e for _, e in results if e is not None]

    def quantile(q):
        return latencies[min(len(latencies) - 1, int(q * len(latencies)))] if latencies else None

    return {"clients": clients, "p50_s": quantile(0.5), "p99_s": quantile(0.99), "max_s": latencies[-1] if
            latencies else None, "errors": len(errors), "error_kinds": sorted(set(errors))}


def test_200_concurrent_requests_are_each_answered_within_2_s(play_server):
    result = load(play_server, 200)
    assert result["errors"] == 0, result
    assert result["max_s"] < 2.0, result


def test_a_foreign_origin_is_refused_with_403(play_server):
    status, body = http_request(play_server, "POST", "/api/move", b'{"x": 0, "y": 0}',
                           {"Origin": "http://evil.example"})
    assert status == 403 and b"evil.example" in body


def test_deep_json_is_a_400(play_server):
    status, body = http_request(play_server, "POST", "/api/step", NESTED.encode())
    assert status == 400 and b"nested more deeply than 8 levels" in body
    status, body = http_request(play_server, "POST", "/api/step", b'{"index": ' + BIG.encode() + b"}")
    assert status == 400 and b"an integer of 5000 digits" in body


def test_idle_connections_are_closed_and_threads_stay_bounded(play_server, monkeypatch):
    from app.interactive import play

    monkeypatch.setattr(play.PlayHandler, "timeout", 0.5)
    before = threading.active_count()
    idle = [socket.create_connection(play_server.server_address[:2]) for _ in range(100)]
    try:
        time.sleep(0.3)
        assert threading.active_count() <= before + play.WORKERS
        status, _ = http_request(play_server, "GET", "/api/state")  # answered while 100 connections sit idle
        assert status == 200
        time.sleep(1.5)
        idle[0].settimeout(5)
        assert idle[0].recv(1) == b""  # the server closed it
    finally:
        for connection in idle:
            connection.close()


def test_a_client_that_went_away_is_no_traceback(play_server, capsys):
    try:
        raise BrokenPipeError(errno.EPIPE, "Broken pipe")
    except BrokenPipeError:
        play_server.handle_error(None, ("127.0.0.1", 1))
    try:
        raise ValueError("a real bug")
    except ValueError:
        play_server.handle_error(None, ("127.0.0.1", 1))
    err = capsys.readouterr().err
    assert "BrokenPipeError" not in err and "a real bug" in err
    # and for real: a client that sends a request and closes before the answer
    for _ in range(20):
        connection = socket.create_connection(play_server.server_address[:2])
        connection.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        connection.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
        connection.close()  # a reset
    time.sleep(0.5)
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.fuzz
@pytest.mark.parametrize("clients", [50, 100, 200])
def test_the_play_server_under_load(play_server, clients, record_property):
    result = load(play_server, clients)
    record_property("load", result)
    assert result["errors"] == 0 and result["max_s"] < 2.0, result
