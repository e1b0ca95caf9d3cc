"""Benchmark the main job and the start-up (run by `make bench-run`): `snippet run` in seconds, refusals at once.

**The main job**: ``snippet run --activity "serve food" -o OUT --force --quiet`` (what ``make run`` does) run
``--repeats`` times as a command of its own: its wall time from the shell, its CPU seconds (the command's and its
other processes', the generator's and the drawer's, user and system), and per phase the wall seconds its
``report.json`` records and the main process's CPU seconds (one more run through :func:`app.make.make_snippet`,
what the command calls, with a :class:`app.run.Phases` that also reads the process's CPU clock; the other
processes' CPU is its own column, they work beside the phases: where the generator's process loads and samples,
the main process's CPU in those phases is its own imports meanwhile).

**Start-up**: ``snippet --help``, ``snippet compile specs/restaurant.yaml`` and refusals of bad input (an unknown
activity for ``generate`` and ``run``, an unknown venue, a missing snippet for ``render``): the median of
``--startup-repeats`` wall times, and its CPU seconds.

With ``--baseline REV`` (e.g. ``74dff92``, main before the pictures were painted with PIL) the same measures run on
that revision too (``git archive`` into a temporary folder, the same interpreter and three.js), alternately with
this tree, and the files of the main job are compared byte for byte (``report.json`` but its ``timings``):
``identical`` (every file), ``kept_identical`` (:data:`KEPT`: the JSON files, the page, the glTF file and the GIF,
report.json without the PNG files' SHA-256; the keyframe pictures' PNG files differ from a baseline that drew them
with matplotlib). The load average is recorded
before and after each measure: on a shared machine wall times grow with the other work, CPU seconds much less.
Prints a table and writes benchmarks/results/run.json. Measures; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from snippet.text import format_table  # noqa: E402

ACTIVITY = "serve food"
# the files whose bytes a faster run keeps (report.json but its timings and the pictures' SHA-256)
KEPT = ("keyframes.json", "snippet.json", "report.json", "snippet.glb", "snippet.html", "snippet.gif")
STARTUP = {
    "--help": ["--help"],
    "compile": ["compile", "specs/restaurant.yaml"],
    "generate, unknown activity": ["generate", "--activity", "juggle", "-o", "{work}/k.json"],
    "run, unknown activity": ["run", "--activity", "juggle", "-o", "{work}/out", "--quiet"],
    "run, unknown venue": ["run", "--activity", ACTIVITY, "--venue", "moon base", "-o", "{work}/out", "--quiet"],
    "render, missing snippet": ["render", "missing.json", "-o", "{work}/pictures"],
}

# one make_snippet with CPU seconds per phase: run in a fresh interpreter, as the command would be
PHASES_DRIVER = """
import json, resource, sys, time
from app import run as end_to_end
from app.make import make_snippet

class Phases(end_to_end.Phases):
    cpu = {}
    def start(self, name, what):
        self.c0 = time.process_time()
        super().start(name, what)
    def done(self, note="", *seconds):  # seconds: a phase another process timed (this tree; not the baseline)
        super().done(note, *seconds)
        self.cpu[self.name] = time.process_time() - self.c0

phases = Phases(quiet=True)
made = make_snippet(sys.argv[1], 0, phases=phases, parallel=True)
children = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"wall": phases.seconds, "cpu": phases.cpu, "drawer_cpu": children.ru_utime + children.ru_stime,
                  "main_cpu": time.process_time()}))
"""


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def _timed(argv: list[str], tree: Path, env: dict) -> tuple[float, float, int]:
    """Wall and CPU seconds (the command and every process it waited for) and the exit code of one command."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    done = subprocess.run(argv, cwd=tree, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, done.returncode


def _environment(tree: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    env["PYTHONPATH"] = str(tree)
    env.setdefault("SNIPPET_THREE", str(ROOT / "node_modules" / "three"))
    return env


def _files(folder: Path) -> dict[str, bytes]:
    out = {}
    for path in sorted(folder.iterdir()):
        data = path.read_bytes()
        if path.name == "report.json":  # every entry, in order, but the timings
            entries = [kv for kv in json.loads(data, object_pairs_hook=list) if kv[0] != "timings"]
            data = json.dumps(entries).encode()
        elif path.name == ".snippet-output.json":  # lists report.json's SHA-256, which the timings change
            manifest = json.loads(data)
            manifest.get("files", {}).pop("report.json", None)
            data = json.dumps(manifest, sort_keys=True).encode()
        out[path.name] = data
    return out


def _kept(name: str, data: bytes | None) -> bytes | None:
    """What of a file :data:`KEPT` compares: all of it, but report.json's SHA-256 of the pictures' PNG files."""
    if name != "report.json" or data is None:
        return data
    entries = json.loads(data)  # _files' lists of [key, value] (objects too), the timings left out already
    entries = [[k, [[f, h] for f, h in v if not f.endswith(".png")] if k == "files" else v] for k, v in entries]
    return json.dumps(entries).encode()


def main_job(tree: Path, work: Path, name: str) -> dict:
    """One ``snippet run`` of the main job from the shell, its files kept in ``work/name``."""
    out = work / name
    argv = [sys.executable, "-m", "app", "run", "--activity", ACTIVITY, "-o", str(out), "--force", "--quiet"]
    load_before = _load()
    wall, cpu, code = _timed(argv, tree, _environment(tree))
    timings = json.loads((out / "report.json").read_text())["timings"] if code == 0 else None
    return {"wall": round(wall, 2), "cpu": round(cpu, 2), "exit": code, "timings": timings,
            "load_before": load_before, "load_after": _load()}


def phases_cpu(tree: Path) -> dict:
    """The main job's phases: wall and main-process CPU seconds each, and the drawing process's CPU."""
    done = subprocess.run([sys.executable, "-c", PHASES_DRIVER, ACTIVITY], cwd=tree, env=_environment(tree),
                          capture_output=True, text=True)
    if done.returncode != 0:
        return {"error": done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "failed"}
    data = json.loads(done.stdout.strip().splitlines()[-1])
    return {"wall": {k: round(v, 3) for k, v in data["wall"].items()},
            "cpu": {k: round(v, 3) for k, v in data["cpu"].items()},
            "main_cpu": round(data["main_cpu"], 2), "drawer_cpu": round(data["drawer_cpu"], 2)}


def startup(tree: Path, work: Path, repeats: int) -> dict:
    rows = {}
    env = _environment(tree)
    for name, argv in STARTUP.items():
        argv = [a.replace("{work}", str(work)) for a in argv]
        load_before = _load()
        runs = [_timed([sys.executable, "-m", "app", *argv], tree, env) for _ in range(repeats)]
        rows[name] = {"wall_median": round(statistics.median(r[0] for r in runs), 3),
                      "cpu_median": round(statistics.median(r[1] for r in runs), 3),
                      "exit": sorted({r[2] for r in runs}), "load_before": load_before, "load_after": _load()}
    return rows


def _baseline_tree(revision: str, work: Path) -> Path:
    tree = work / f"baseline-{revision.replace('/', '-')}"
    tree.mkdir()
    archive = subprocess.run(["git", "archive", revision], cwd=ROOT, capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    return tree


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs of the main job (per tree)")
    parser.add_argument("--startup-repeats", type=int, default=5, help="runs of each start-up command (median)")
    parser.add_argument("--baseline", metavar="REV", help="also measure this git revision, alternately")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "run.json"))
    args = parser.parse_args()
    results: dict = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                                 "platform": platform.platform()},
                     "command": f'snippet run --activity "{ACTIVITY}" -o OUT --force --quiet', "trees": {}}
    with tempfile.TemporaryDirectory(prefix="bench-run-") as scratch:
        work = Path(scratch)
        trees = {"this tree": ROOT}
        if args.baseline:
            trees[args.baseline] = _baseline_tree(args.baseline, work)
        for name in trees:
            results["trees"][name] = {"runs": []}
        for repeat in range(args.repeats):  # alternately, so that both see the same load
            for name, tree in trees.items():
                row = main_job(tree, work, f"{name.replace(' ', '-').replace('/', '-')}-{repeat}")
                results["trees"][name]["runs"].append(row)
                print(f"{name} run {repeat + 1}: {row['wall']} s wall, {row['cpu']} CPU s, load {row['load_after']}",
                      file=sys.stderr)
        for name, tree in trees.items():
            entry = results["trees"][name]
            walls = [r["wall"] for r in entry["runs"] if r["exit"] == 0]
            cpus = [r["cpu"] for r in entry["runs"] if r["exit"] == 0]
            entry["wall_median"] = statistics.median(walls) if walls else None
            entry["cpu_median"] = statistics.median(cpus) if cpus else None
            entry["phases"] = phases_cpu(tree)
            entry["startup"] = startup(tree, work, args.startup_repeats)
            print(f"{name}: phases and start-up measured, load {_load()}", file=sys.stderr)
        if args.baseline:
            ours = _files(work / "this-tree-0")
            theirs = _files(work / f"{args.baseline.replace(' ', '-').replace('/', '-')}-0")
            results["identical"] = ours == theirs
            results["differing_files"] = sorted(n for n in set(ours) | set(theirs) if ours.get(n) != theirs.get(n))
            # the files that must not change with the drawing's speed (the pictures' PNG files may: a renderer of
            # their own since 74dff92), and the manifest, which lists every file's SHA-256
            kept = [n for n in sorted(set(ours) | set(theirs)) if n in KEPT]
            results["kept_files"] = kept
            results["kept_identical"] = all(_kept(n, ours.get(n)) == _kept(n, theirs.get(n)) for n in kept)

    names = list(results["trees"])
    phase_names = list(next(iter(results["trees"].values()))["phases"].get("wall", {}))
    rows = [["wall from the shell (median)"] + [f"{results['trees'][n]['wall_median']} s" for n in names],
            ["CPU, all processes (median)"] + [f"{results['trees'][n]['cpu_median']} s" for n in names]]
    for phase in phase_names:
        rows.append([f"  {phase}: wall / main CPU"] + [
            f"{results['trees'][n]['phases'].get('wall', {}).get(phase, '-')} / "
            f"{results['trees'][n]['phases'].get('cpu', {}).get(phase, '-')}" for n in names])
    rows.append(["  other processes' CPU (generator, drawer)"] + [
        f"{results['trees'][n]['phases'].get('drawer_cpu', '-')} s" for n in names])
    for command in STARTUP:
        rows.append([f"{command} (median wall / CPU)"] + [
            f"{results['trees'][n]['startup'][command]['wall_median']} / "
            f"{results['trees'][n]['startup'][command]['cpu_median']} s" for n in names])
    print(format_table(["measure", *names], rows))
    if args.baseline:
        print(f"files identical: {results['identical']}" + (f" (differ: {', '.join(results['differing_files'])})"
                                                            if results["differing_files"] else ""))
        print(f"{', '.join(results['kept_files'])} identical: {results['kept_identical']}")
    Path(args.out).write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
