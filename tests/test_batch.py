"""`snippet batch` and the one-run entry point: the same bytes as `snippet run` whatever the workers (the process
pool, Ray's local cluster), a killed worker, resuming after an interrupt, a failing seed, bad input.

Dataset-only formats, the tiny generator and a small solver budget keep it quick: each batch starts its workers
(spawned, each importing torch), which is most of the time here."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

from app import batch as many
from app.cli import main
from app.make import DATASET, make_snippet, parse_formats
from app.run import draw_keyframes
from dsl.spec import load_spec
from generator.checkpoint import load_model
from snippet import guard
from snippet.errors import UserError

ROOT = Path(__file__).resolve().parent.parent
LABEL = "serve food"
ITERATIONS = 60
MAX_KEYFRAMES = 3
SEARCH = 400  # seeds looked at for the fixture's small and failing ones


@pytest.fixture(scope="module")
def seeds(tiny_model_path) -> dict:
    """Seeds of the tiny model in the restaurant: ``small``, those whose keyframes have a few instances each (a
    quick snippet), and ``failing``, one no draw of which the spec accepts (a seed that fails every time)."""
    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    trained = load_model(tiny_model_path)
    small, failing = [], None
    for s in range(SEARCH):
        if len(small) >= 4 and failing is not None:
            break
        try:
            keyframes = draw_keyframes(trained.model, LABEL, s, MAX_KEYFRAMES, spec).sample.keyframes
        except UserError:
            failing = s if failing is None else failing
            continue
        if all(len(f.nodes) <= 12 for f in keyframes):
            small.append(s)
    if len(small) < 4 or failing is None:
        pytest.fail(f"seeds 0..{SEARCH - 1} of the tiny model: {len(small)} small, failing {failing}; "
                    "the test needs 4 and 1")
    return {"small": small, "failing": failing}


def _job(model: Path) -> many.Job:
    return many.Job(LABEL, model=str(model), formats=DATASET, iterations=ITERATIONS, max_keyframes=MAX_KEYFRAMES)


def _lines(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / many.MANIFEST_FILE).read_text().splitlines()]


def _same(a: Path, b: Path) -> None:
    """Two snippet folders hold the same files, byte for byte (``report.json`` but its ``timings``)."""
    names = sorted(p.name for p in a.iterdir() if p.name != guard.MANIFEST)
    assert names == sorted(p.name for p in b.iterdir() if p.name != guard.MANIFEST)
    for name in names:
        x, y = (a / name).read_bytes(), (b / name).read_bytes()
        if name == "report.json":
            x, y = json.loads(x), json.loads(y)
            assert x.pop("timings") and y.pop("timings")
        assert x == y, f"{a / name} and {b / name} differ"


@pytest.fixture(scope="module")
def pooled(tiny_model_path, seeds, tmp_path_factory):
    """Three small seeds in the default process pool, two workers: one of them makes two snippets."""
    out = tmp_path_factory.mktemp("pool") / "batch"
    chosen = seeds["small"][:3]
    summary = many.run_batch(_job(tiny_model_path), chosen, out, workers=2, progress=False)
    return out, chosen, summary


def test_a_pool_batch_is_what_one_run_makes_byte_for_byte(pooled, tiny_model_path, tmp_path):
    out, chosen, summary = pooled
    assert sorted(summary.made) == sorted(chosen) and not summary.failed and not summary.skipped
    lines = _lines(out)
    assert sorted(line["seed"] for line in lines) == sorted(chosen)
    for line in lines:
        folder = out / line["folder"]
        assert line["status"] == "ok" and line["check"]["passed"] in (True, False)
        assert line["files"] == {p.name: many.sha256(p.read_bytes()) for p in folder.iterdir()
                                 if p.name != guard.MANIFEST}
        assert set(line["files"]) == {"keyframes.json", "snippet.json", "report.json"}
        assert {"cpu", "wall", "overhead", "instantiate"} <= set(line["timings"])
        report = json.loads((folder / "report.json").read_bytes())
        assert line["constraints"] == report["constraints"]
    # in this process, one after another (the inputs kept from the first), as `snippet run --formats dataset` does
    for seed in chosen:
        made = make_snippet(LABEL, seed, model=tiny_model_path, formats=DATASET, iterations=ITERATIONS,
                            max_keyframes=MAX_KEYFRAMES)
        made.write(tmp_path / str(seed))
        _same(out / many.folder_name(seed), tmp_path / str(seed))
    assert main(["run", "--activity", LABEL, "--seed", str(chosen[-1]), "--model", str(tiny_model_path),
                 "--iterations", str(ITERATIONS), "--max-keyframes", str(MAX_KEYFRAMES), "--formats", "dataset",
                 "--quiet", "-o", str(tmp_path / "run")]) == 0
    _same(out / many.folder_name(chosen[-1]), tmp_path / "run")


def test_a_batch_on_rays_local_cluster_equals_the_pools(pooled, tiny_model_path, tmp_path):
    pytest.importorskip("ray")
    out, chosen, _ = pooled
    summary = many.run_batch(_job(tiny_model_path), chosen, tmp_path / "ray", workers=2, ray="auto", progress=False)
    assert sorted(summary.made) == sorted(chosen) and not summary.failed
    for seed in chosen:
        _same(out / many.folder_name(seed), tmp_path / "ray" / many.folder_name(seed))
    assert len({line["worker"] for line in _lines(tmp_path / "ray")}) >= 1


@contextlib.contextmanager
def _two_node_cluster(temp: Path):
    """A Ray cluster of two nodes on this machine, one CPU each, started as a user starts one with Ray's own
    ``ray start`` (a head, then a second node joining its address; workers at niceness 0); its address. Both are
    killed with their process groups after."""
    ray_cli = Path(sys.executable).with_name("ray")
    with socket.socket() as free:
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    address = f"127.0.0.1:{port}"
    env = os.environ | {"RAY_worker_niceness": "0", "RAY_USAGE_STATS_ENABLED": "0"}
    common = ["--block", "--num-cpus=1", "--node-ip-address=127.0.0.1"]
    nodes = [subprocess.Popen([str(ray_cli), "start", "--head", f"--port={port}", "--include-dashboard=false",
                               f"--temp-dir={temp}", *common], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)]
    try:
        deadline = time.monotonic() + 60
        while subprocess.run([str(ray_cli), "status", f"--address={address}"], env=env, capture_output=True).returncode:
            assert time.monotonic() < deadline and nodes[0].poll() is None, "the Ray head did not start"
            time.sleep(0.5)
        nodes.append(subprocess.Popen([str(ray_cli), "start", f"--address={address}", *common], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        while b"2 node" not in _alive_nodes(ray_cli, address, env):
            assert time.monotonic() < deadline and nodes[1].poll() is None, "the second Ray node did not join"
            time.sleep(0.5)
        yield address
    finally:
        for node in nodes:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(node.pid, signal.SIGKILL)
            node.wait()


def _alive_nodes(ray_cli: Path, address: str, env: dict) -> bytes:
    status = subprocess.run([str(ray_cli), "status", f"--address={address}"], env=env, capture_output=True).stdout
    active = status.split(b"Active:")[-1].split(b"Pending:")[0]
    return b"%d node" % active.count(b"node_")


def test_a_batch_joining_a_two_node_ray_cluster_by_address_equals_the_pools(pooled, tiny_model_path, tmp_path):
    """``--ray ADDRESS``: the batch joins a cluster somebody started, its seeds run on both nodes at once (two
    in flight, one CPU per node and per task), and every file is the pool's, byte for byte."""
    pytest.importorskip("ray")
    out, chosen, _ = pooled
    # Ray's sockets live under its temp folder, whose path must stay short (a Unix socket's is at most 107 bytes)
    with tempfile.TemporaryDirectory(prefix="ray-", dir="/tmp") as temp, _two_node_cluster(Path(temp)) as address:
        summary = many.run_batch(_job(tiny_model_path), chosen, tmp_path / "cluster", ray=address, progress=False)
    assert sorted(summary.made) == sorted(chosen) and not summary.failed
    for seed in chosen:
        _same(out / many.folder_name(seed), tmp_path / "cluster" / many.folder_name(seed))
    assert len({line["node"] for line in _lines(tmp_path / "cluster")}) == 2


def test_a_worker_killed_midway_and_the_batch_still_makes_every_seed_once(pooled, tiny_model_path, seeds, tmp_path):
    import multiprocessing

    out, _, _ = pooled
    chosen = seeds["small"][:4]
    killed = []

    def kill_one():  # the first worker, while it starts on its first seed (spawning and importing take seconds)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not killed:
            children = multiprocessing.active_children()
            if children:
                time.sleep(0.5)
                os.kill(children[0].pid, signal.SIGKILL)
                killed.append(children[0].pid)
            time.sleep(0.05)

    killer = threading.Thread(target=kill_one)
    killer.start()
    summary = many.run_batch(_job(tiny_model_path), chosen, tmp_path / "b", workers=2, progress=False)
    killer.join()
    assert killed
    lines = _lines(tmp_path / "b")
    made = [line["seed"] for line in lines if line["status"] == "ok"]
    assert sorted(made) == sorted(chosen)  # every seed, exactly once
    lost = [line for line in lines if line["status"] == "failed"]
    assert lost and all(line["message"] == many.LOST and line["retry"] for line in lost)
    assert not summary.failed and set(summary.retried) == {line["seed"] for line in lost}
    assert sorted(p.name for p in (tmp_path / "b").iterdir()) == sorted(
        [many.BATCH_FILE, many.MANIFEST_FILE] + [many.folder_name(s) for s in chosen])
    for seed in set(chosen) & set(pooled[1]):
        _same(out / many.folder_name(seed), tmp_path / "b" / many.folder_name(seed))


def test_a_seed_submitted_after_a_worker_died_goes_to_a_new_pool(tiny_model_path, seeds):
    """The pool breaks when a worker dies, before the batch's next wait sees it: a seed submitted in between is
    given to a new pool (it raised BrokenProcessPool from submit and ended the batch), the lost one comes back
    lost, and the new pool is not retired by it."""
    runner = many.PoolRunner(workers=1)
    first, second = seeds["small"][:2]
    try:
        runner.submit(_job(tiny_model_path), first)
        broken = runner.executor
        deadline = time.monotonic() + 60
        while not getattr(broken, "_processes", None):
            assert time.monotonic() < deadline
            time.sleep(0.05)
        for process in list(broken._processes.values()):
            os.kill(process.pid, signal.SIGKILL)
        while not broken._broken:
            assert time.monotonic() < deadline, "the pool never noticed its worker died"
            time.sleep(0.05)
        runner.submit(_job(tiny_model_path), second)
        assert runner.executor is not broken
        outcomes = []
        while runner.busy:
            outcomes += runner.wait()
    finally:
        runner.close(abort=True)
    by_seed = {outcome["seed"]: outcome for outcome in outcomes}
    assert by_seed[first] == {"seed": first, "ok": False, "message": many.LOST}
    assert by_seed[second]["ok"], by_seed[second]


def test_an_interrupted_batch_leaves_complete_snippets_and_is_taken_up(pooled, tiny_model_path, seeds, tmp_path):
    out, _, _ = pooled
    chosen = seeds["small"][:3]
    target = tmp_path / "b"

    def interrupt(seed):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        many.run_batch(_job(tiny_model_path), chosen, target, workers=1, progress=False, on_written=interrupt)
    first = _lines(target)
    assert len(first) == 1 and first[0]["status"] == "ok"
    names = sorted(p.name for p in target.iterdir())
    assert names == sorted([many.BATCH_FILE, first[0]["folder"], many.MANIFEST_FILE])  # no staging, no partial one
    # an interrupt that also cut the manifest's line in two, and left a staging folder behind
    text = (target / many.MANIFEST_FILE).read_bytes()
    (target / many.MANIFEST_FILE).write_bytes(text[:len(text) // 2])
    (target / ".seed-000099.x1y2").mkdir()
    (target / ".seed-000099.x1y2" / "snippet.json").write_text("{")

    summary = many.run_batch(_job(tiny_model_path), chosen, target, workers=1, progress=False)
    assert summary.skipped == [first[0]["seed"]]
    assert sorted(summary.made) == sorted(set(chosen) - {first[0]["seed"]})
    lines = _lines(target)
    assert sorted(line["seed"] for line in lines) == sorted(chosen) and all(x["status"] == "ok" for x in lines)
    assert sorted(p.name for p in target.iterdir()) == sorted(
        [many.BATCH_FILE, many.MANIFEST_FILE] + [many.folder_name(s) for s in chosen])
    for seed in set(chosen) & set(pooled[1]):
        _same(out / many.folder_name(seed), target / many.folder_name(seed))
    # a third time: nothing to do, no worker started
    again = many.run_batch(_job(tiny_model_path), chosen, target, workers=1, progress=False)
    assert sorted(again.skipped) == sorted(chosen) and not again.made and len(_lines(target)) == len(chosen)


def test_a_failing_seed_is_recorded_tried_again_and_the_others_are_made(pooled, tiny_model_path, seeds, tmp_path):
    out, _, _ = pooled
    bad = seeds["failing"]
    chosen = [pooled[1][0], bad, pooled[1][1]]
    summary = many.run_batch(_job(tiny_model_path), chosen, tmp_path / "b", workers=2, progress=False)
    assert list(summary.failed) == [bad] and "do not fit the restaurant spec" in summary.failed[bad]
    assert sorted(summary.made) == sorted(set(chosen) - {bad})
    failed = [line for line in _lines(tmp_path / "b") if line["seed"] == bad]
    assert [(x["status"], x["attempt"], x["retry"]) for x in failed] == [("failed", 1, True), ("failed", 2, False)]
    assert failed[0]["message"] == summary.failed[bad]
    assert not (tmp_path / "b" / many.folder_name(bad)).exists()
    for seed in set(chosen) - {bad}:
        _same(out / many.folder_name(seed), tmp_path / "b" / many.folder_name(seed))
    table = many.summary_table(summary, tmp_path / "b")
    assert f"seed {bad} failed: the keyframes generated" in table
    assert "failed (after a retry)     1" in table


def test_the_command_line(pooled, tiny_model_path, seeds, tmp_path, capsys):
    out, chosen, _ = pooled
    argv = ["batch", "--activity", LABEL, "--model", str(tiny_model_path), "--iterations", str(ITERATIONS),
            "--max-keyframes", str(MAX_KEYFRAMES), "--quiet", "-o", str(out)]
    lowest = min(chosen)
    # the pooled batch's folder, taken up: its seeds are complete, so nothing runs
    assert main([*argv, "--seeds", f"{lowest}:{lowest + 1}", "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "complete before (skipped)  1" in printed and "made now                   0" in printed
    for extra, message in [(["--seeds", "5:2"], "--seeds 5:2: expected A:B"),
                           (["--count", "2", "--formats", "png"], "unknown format 'png'"),
                           (["--count", "2", "--formats", "all"], "a batch made with other settings (formats")]:
        assert main([*argv, *extra]) == 2
        assert message in capsys.readouterr().err
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    assert main([*argv[:-1], str(tmp_path / "other"), "--count", "1"]) == 2
    assert "not a batch's" in capsys.readouterr().err
    assert main([*argv[:-1], str(tmp_path / "new"), "--count", "1", "--activity", "juggle"]) == 2
    assert "unknown activity 'juggle'" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


def test_formats():
    assert parse_formats("default") == ("keyframes", "snippet", "pictures", "gif", "html", "glb")
    assert parse_formats("all") == ("keyframes", "snippet", "pictures", "gif", "html", "glb", "bvh", "usd")
    assert parse_formats("usd,glb,bvh") == ("glb", "bvh", "usd")
    assert parse_formats("dataset,gif") == ("keyframes", "snippet", "gif")
    with pytest.raises(UserError, match="unknown format 'mp4'"):
        parse_formats("snippet,mp4")
