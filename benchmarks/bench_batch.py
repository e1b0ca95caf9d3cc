"""Benchmark ``snippet batch`` (run by `make bench-batch`): snippets per hour on this machine.

For dataset-only formats (keyframes and snippet JSON, the report) and complete ones (every file ``snippet run``
writes), with 1 and 2 workers, in the process pool and on Ray's local cluster, all in this one run: the batch's
wall time (starting the workers and Ray included: a short batch pays it), snippets per hour, the CPU seconds per
snippet in its worker, the cores the workers got (their CPU seconds over the wall time), the speed-up of 2 workers
over 1, and the runners' overhead per task (the time from submitting a seed to its files in this process, less the
worker's own time; median over the tasks that were not their worker's first, whose start and imports it would
otherwise count). Every configuration's files are compared with the first's (``report.json`` but its timings):
``identical`` says they are the same. Then a projection of 100,000 snippets on 1, 10 and 100 machines like this one
(2 cores), from the measured CPU seconds per snippet plus Ray's overhead per task, assuming the tasks spread
evenly.

``steady per hour``: the rate after every worker sent its first snippet (their start, imports and model loading
left out: what a long batch runs at). The load average of the machine is recorded before and after each
configuration: on a shared machine the speed-up and the rates are depressed by the other work. Prints a table
and writes benchmarks/results/batch.json. Measures; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from app.batch import MANIFEST_FILE, Job, folder_name, run_batch  # noqa: E402
from app.make import DATASET, FORMATS  # noqa: E402
from snippet.text import format_table  # noqa: E402

SNIPPETS = 100_000
MACHINES = (1, 10, 100)
CORES = 2  # of a machine like this one


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def _files(folder: Path) -> dict[str, bytes]:
    out = {}
    for path in sorted(folder.iterdir()):
        if path.name.startswith("."):
            continue
        data = path.read_bytes()
        if path.name == "report.json":
            report = json.loads(data)
            report.pop("timings")
            data = json.dumps(report, sort_keys=True).encode()
        out[path.name] = data
    return out


def measure(job: Job, seeds: list[int], workers: int, ray: str | None, work: Path) -> dict:
    out = work / f"{'ray' if ray else 'pool'}-{workers}-{len(job.formats)}"
    before = _load()
    started = time.perf_counter()
    arrived: list[float] = []
    summary = run_batch(job, seeds, out, workers=workers, ray=ray, progress=False,
                        on_written=lambda seed: arrived.append(time.perf_counter()))
    seconds = time.perf_counter() - started
    # once every worker has sent its first snippet (started, imported, loaded), the rate of the rest
    steady = ((len(arrived) - workers) / (arrived[-1] - arrived[workers - 1]) * 3600
              if len(arrived) > workers and arrived[-1] > arrived[workers - 1] else None)
    lines = [json.loads(x) for x in (out / MANIFEST_FILE).read_text().splitlines()]
    ok = [x for x in lines if x["status"] == "ok"]
    first_of_worker, warm = set(), []
    for line in ok:  # in the order they came back: a worker's first task paid for its start
        if line["worker"] in first_of_worker:
            warm.append(line["timings"]["overhead"])
        first_of_worker.add(line["worker"])
    cpu = [x["timings"]["cpu"] for x in ok]
    wall = [x["timings"]["wall"] for x in ok]
    return {"runner": "ray" if ray else "pool", "workers": workers, "formats": list(job.formats),
            "seeds": seeds, "made": len(ok), "failed": len(summary.failed), "seconds": round(seconds, 2),
            "per_hour": round(len(ok) / seconds * 3600, 1),
            "steady_per_hour": round(steady, 1) if steady else None,
            "first_result_s": round(arrived[0] - started, 2) if arrived else None,
            "cpu_per_snippet": round(statistics.mean(cpu), 2) if cpu else None,
            "worker_wall_per_snippet": round(statistics.mean(wall), 2) if wall else None,
            # the cores the batch's workers got, on average: on a shared machine, less than ``workers``
            "cores_used": round(sum(cpu) / seconds, 2),
            "overhead_warm_median": round(statistics.median(warm), 3) if warm else None,
            "overhead_all": [x["timings"]["overhead"] for x in ok],
            "load_before": before, "load_after": _load(), "folder": out}


def drawing(activity: str, repeats: int) -> dict:
    """One complete run's drawing (keyframe pictures and GIF) in this process alone and with the second process
    beside it (``make_snippet(parallel=True)``, what ``snippet run`` does), alternately, the same bytes."""
    from app.make import make_snippet

    make_snippet(activity, 0, formats=DATASET)  # the inputs loaded before timing
    seconds: dict[str, list[float]] = {"serial": [], "parallel": []}
    files = {}
    for _ in range(repeats):
        for name, parallel in (("serial", False), ("parallel", True)):
            made = make_snippet(activity, 0, formats=FORMATS, parallel=parallel)
            seconds[name].append(made.report["timings"]["render"] + made.report["timings"]["gif"])
            files[name] = {k: v for k, v in made.files.items() if k != "report.json"}
    return {"seed": 0, "repeats": repeats, "seconds": seconds, "load": _load(),
            "median": {k: round(statistics.median(v), 2) for k, v in seconds.items()},
            "identical": files["serial"] == files["parallel"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--activity", default="serve food")
    parser.add_argument("--dataset-seeds", type=int, default=32, help="seeds per dataset-only configuration")
    parser.add_argument("--complete-seeds", type=int, default=8, help="seeds per complete configuration")
    parser.add_argument("--runners", default="pool,ray")
    parser.add_argument("--drawing-repeats", type=int, default=2, help="complete runs each way, serial and parallel")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "batch.json"))
    args = parser.parse_args()
    runners = [None if r == "pool" else "auto" for r in args.runners.split(",")]
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as work:
        for formats, count in ((DATASET, args.dataset_seeds), (FORMATS, args.complete_seeds)):
            job = Job(args.activity, formats=formats)
            seeds = list(range(count))
            reference = None
            for ray in runners:
                for workers in (1, 2):
                    row = measure(job, seeds, workers, ray, Path(work))
                    folder = row.pop("folder")
                    files = {s: _files(folder / folder_name(s)) for s in seeds if (folder / folder_name(s)).is_dir()}
                    reference = reference or files
                    row["identical"] = files == reference
                    rows.append(row)
                    print(f"{row['runner']} x{workers} {'dataset' if formats == DATASET else 'complete'}: "
                          f"{row['made']} in {row['seconds']} s, {row['per_hour']}/h, load {row['load_after']}",
                          file=sys.stderr)

    drawn = drawing(args.activity, args.drawing_repeats) if args.drawing_repeats else None

    def find(runner, workers, formats):
        return next((r for r in rows if r["runner"] == runner and r["workers"] == workers
                     and r["formats"] == list(formats)), None)

    speedups = {}
    for runner in ("pool", "ray"):
        for name, formats in (("dataset", DATASET), ("complete", FORMATS)):
            one, two = find(runner, 1, formats), find(runner, 2, formats)
            if one and two:
                speedups[f"{runner} {name}"] = round(one["seconds"] / two["seconds"], 2)
    warm = [r["overhead_warm_median"] for r in rows if r["runner"] == "ray" and r["overhead_warm_median"] is not None]
    ray_overhead = statistics.median(warm) if warm else None
    pool_warm = [r["overhead_warm_median"] for r in rows if r["runner"] == "pool"
                 and r["overhead_warm_median"] is not None]
    projection = {}
    for name, formats in (("dataset", DATASET), ("complete", FORMATS)):
        one = find("pool", 1, formats)
        if one is None or one["cpu_per_snippet"] is None:
            continue
        per_task = one["cpu_per_snippet"] + (ray_overhead or 0.0)
        projection[name] = {"cpu_seconds_per_snippet": one["cpu_per_snippet"],
                            "ray_overhead_per_task": ray_overhead,
                            **{f"{m}_machines_hours": round(SNIPPETS * per_task / (CORES * m) / 3600, 2)
                               for m in MACHINES}}
    result = {"activity": args.activity, "machine": {"cores": os.cpu_count(), "python": platform.python_version(),
                                                      "shared": "yes: 2 cores shared with other work; see load"},
              "rows": rows, "speedup_2_over_1": speedups,
              "ray_overhead_per_task_median": ray_overhead,
              "pool_overhead_per_task_median": statistics.median(pool_warm) if pool_warm else None,
              "projection_100000": projection, "one_run_drawing": drawn}
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    table = [[r["runner"], str(r["workers"]), "dataset" if r["formats"] == list(DATASET) else "complete",
              str(r["made"]), f"{r['seconds']:.1f}", f"{r['per_hour']:.0f}",
              f"{r['steady_per_hour']:.0f}" if r["steady_per_hour"] else "-", f"{r['cpu_per_snippet']}",
              f"{r['cores_used']}",
              f"{r['overhead_warm_median']}", " ".join(map(str, r["load_before"][:1] + r["load_after"][:1])),
              "yes" if r["identical"] else "NO"] for r in rows]
    print(format_table(["runner", "workers", "formats", "made", "wall s", "per hour", "steady per hour", "CPU s each",
                        "cores used", "overhead s", "load 1 min (before after)", "identical"], table))
    print("speed-up 2 workers over 1:", speedups)
    for name, p in projection.items():
        print(f"100,000 {name} snippets: " + ", ".join(f"{m} machines {p[f'{m}_machines_hours']} h" for m in MACHINES))
    if drawn:
        print(f"one run's drawing (pictures and GIF), median of {drawn['repeats']}: "
              f"serial {drawn['median']['serial']} s, with a second process {drawn['median']['parallel']} s; "
              f"identical bytes: {drawn['identical']}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
