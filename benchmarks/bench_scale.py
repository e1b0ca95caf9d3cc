"""How instantiation scales (run by `make bench-scale`): time, memory and quality against instances and keyframes.

Dinner services (``benchmarks/dinner_service.py``: ten instances a table, three seated customers and a waiter
each) of 1 to 10 tables (10 to 100 instances) at 10 keyframes, and of 5 to 40 keyframes at 4 tables, plus the
issue's target, 10 tables over 40 keyframes. Each run is a fresh process (numpy's threads pinned to 1; where the
machine has a second core, the budget rule's tries of a large stage and half of the walks' check are worked out in
forked processes, ``solver.beside``) that compiles the snippet and instantiates it at the default budget
(:func:`solver.pipeline.budget`) with seed 0, then animates it and has ``snippet check``
(``app.check.check_snippet``) judge it as ``benchmarks/bench_plausibility.py`` does. Measured per run: the CPU
seconds of compiling and of instantiating (this process's and the second processes', which are also kept apart as
``beside_cpu_s``), the wall seconds of instantiating and the load average after it, the process's peak resident
memory and the largest of the second processes' (``beside_peak_mb``: forks, sharing the first's pages),
constraints met, collisions, the check's verdict and the iterations spent.
With ``--seeds N`` every size of the two sweeps runs with solver seeds 0 to N-1 (the target with seed 0): one seed's
time depends on whether its groups meet early (the budget rule) or spend their whole budget, so the table, the
fits and the plot take each size's median (:func:`medians`), and every seed's run is kept in the record.
Fitted: the exponent of CPU time and of memory against instances, keyframes and constraints (least squares on
the logarithms), and the time's split into the iterations' and the CPU seconds per iteration's. Prints a table,
writes benchmarks/results/scale.json and draws docs/images/scale.png. Measures; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core
    os.environ.setdefault(_name, "1")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

INSTANCES = (1, 2, 4, 6, 8, 10)  # tables, at INSTANCES_AT keyframes
INSTANCES_AT = 10
KEYFRAMES = (5, 10, 20, 40)  # at KEYFRAMES_TABLES tables
KEYFRAMES_TABLES = 4
TARGET = (10, 40)


def one(tables: int, keyframes: int, check: bool, options: dict | None = None, seed: int = 0) -> dict:
    """One run, in this process: what :func:`main` records of it (``options``: the solver backend's, e.g.
    ``{"finish_every": 0}`` to compare without the budget rule; ``seed``: the solver's)."""
    from dinner_service import dinner_service, dinner_spec

    from constraints.compiler import check_descriptions, compile_constraints
    from solver.pipeline import instantiate

    snippet = dinner_service(tables, keyframes)
    with tempfile.TemporaryDirectory() as folder:
        spec = dinner_spec(tables, folder)
        started = time.process_time()
        compiled = compile_constraints(spec, snippet.keyframes)
        check_descriptions(spec, snippet.keyframes)
        compiled_at = time.process_time()
        wall = time.perf_counter()
        beside = resource.getrusage(resource.RUSAGE_CHILDREN)
        result = instantiate(compiled, seed=seed, label=snippet.label, options=options)
        solved_at = time.process_time()
        wall = time.perf_counter() - wall
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # kilobytes on Linux
        # the second processes (solver.beside: the budget rule's tries, half of the walks' check), each joined by now
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        beside_cpu = (after.ru_utime + after.ru_stime) - (beside.ru_utime + beside.ru_stime)
        out = {"tables": tables, "keyframes": keyframes, "seed": seed, "instances": len(compiled.instances),
               "constraints": result.total, "compile_cpu_s": round(compiled_at - started, 2),
               "solve_cpu_s": round(solved_at - compiled_at + beside_cpu, 2), "solve_wall_s": round(wall, 2),
               "beside_cpu_s": round(beside_cpu, 2),
               "beside_peak_mb": round(after.ru_maxrss * 1024 / 2 ** 20, 1) if beside_cpu > 0 else 0.0,
               "load_average": round(os.getloadavg()[0], 2), "peak_mb": round(peak / 2 ** 20, 1),
               "met": round(result.satisfied / result.total, 4), "collisions": len(result.collisions),
               "iterations": result.nit, "solves": len(result.stages) // result.n_stages,
               **({"options": options} if options else {})}
        if check:
            from bench_plausibility import judge

            verdict, animated, checked = judge(result.snippet, spec)
            out.update(passed=verdict["passed"], failures={k: n for k, n in verdict["counts"].items() if n},
                       animate_s=round(animated, 2), check_s=round(checked, 2))
    return out


def fit(xs, ys) -> float:
    """The exponent b of y = a x^b by least squares on the logarithms.

    >>> round(fit([1, 2, 4, 8], [3, 6, 12, 24]), 6), round(fit([1, 2, 4], [1, 4, 16]), 6)
    (1.0, 2.0)
    """
    import numpy as np

    return float(np.polyfit(np.log(np.asarray(xs, dtype=float)), np.log(np.asarray(ys, dtype=float)), 1)[0])


def plot(runs: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sweeps = (("instances", [r for r in runs if r["sweep"] == "instances"]),
              ("keyframes", [r for r in runs if r["sweep"] == "keyframes"]))
    figure, axes = plt.subplots(1, 4, figsize=(17, 3.8))
    per_iteration = axes[3].twinx()  # the time is the iterations times each one's cost: both, against constraints
    for name, rows in sweeps:
        if not rows:
            continue
        label = (f"{name} ({INSTANCES_AT} keyframes)" if name == "instances"
                 else f"keyframes ({KEYFRAMES_TABLES} tables)")
        c = [r["constraints"] for r in rows]
        line, = axes[0].loglog(c, [r["solve_cpu_s"] for r in rows], "o-", label=label + ", CPU")
        if all("solve_wall_s" in r for r in rows):  # the wall: less where a second core takes some of the work
            axes[0].loglog(c, [r["solve_wall_s"] for r in rows], "o--", color=line.get_color(), fillstyle="none",
                           label=label + ", wall")
        axes[1].loglog(c, [r["peak_mb"] for r in rows], "o-", label=label)
        axes[2].semilogx(c, [100 * r["met"] for r in rows], "o-", label=label)
        if all(r.get("iterations") for r in rows):
            axes[3].loglog(c, [r["iterations"] for r in rows], "o-", label=label + ", iterations")
            per_iteration.semilogx(c, [1000 * r["solve_cpu_s"] / r["iterations"] for r in rows], "s:",
                                   color=line.get_color(), fillstyle="none", label=label + ", CPU ms each (right)")
    target = [r for r in runs if r["sweep"] == "target"]
    for r in target:
        axes[0].loglog([r["constraints"]], [r["solve_cpu_s"]], "k*", markersize=12, label="10 tables, 40 keyframes")
        if "solve_wall_s" in r:
            axes[0].loglog([r["constraints"]], [r["solve_wall_s"]], "k*", markersize=12, fillstyle="none",
                           label="... its wall")
        axes[1].loglog([r["constraints"]], [r["peak_mb"]], "k*", markersize=12)
        axes[2].semilogx([r["constraints"]], [100 * r["met"]], "k*", markersize=12)
        if r.get("iterations"):
            axes[3].loglog([r["constraints"]], [r["iterations"]], "k*", markersize=12)
            per_iteration.semilogx([r["constraints"]], [1000 * r["solve_cpu_s"] / r["iterations"]], "ks",
                                   fillstyle="none")
    c = sorted(r["constraints"] for r in runs)
    if c:
        axes[0].loglog([c[0], c[-1]], [60.0 * c[0] / 8000, 60.0 * c[-1] / 8000], ":", color="grey",
                       label="linear, 60 s at 8,000")
        axes[1].loglog([c[0], c[-1]], [50.0 * c[0] / 1000, 50.0 * c[-1] / 1000], ":", color="grey",
                       label="50 MB per 1,000")
    axes[2].axhline(98, color="grey", linestyle=":", label="98%")
    per_iteration.set_ylim(bottom=0)
    per_iteration.set_ylabel("CPU ms an iteration")
    for ax, title in zip(axes, ("instantiation seconds", "peak memory (MB)", "constraints met (%)",
                                "iterations (CPU ms each: right)"), strict=True):
        ax.set_title(title)
        ax.set_xlabel("constraints")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[1].legend(fontsize=7)
    handles, labels = axes[3].get_legend_handles_labels()
    more = per_iteration.get_legend_handles_labels()
    axes[3].legend(handles + more[0], labels + more[1], fontsize=6, loc="lower right")
    figure.tight_layout()
    figure.savefig(path, dpi=110)


def medians(runs: list[dict]) -> list[dict]:
    """One record per size of ``runs`` (each seed's): the median of its seeds' CPU and wall seconds and peak memory,
    the lowest share met, the most collisions, passed only where every seed passed, and each seed's CPU seconds.

    >>> rows = [{"sweep": "instances", "tables": 1, "keyframes": 5, "seed": s, "solve_cpu_s": c, "solve_wall_s": c,
    ...          "peak_mb": 50.0, "met": m, "collisions": 0, "passed": p, "failures": f}
    ...         for s, c, m, p, f in ((0, 2.0, 1.0, True, {}), (1, 9.0, 0.99, False, {"walker-collision": 1}),
    ...                                (2, 3.0, 1.0, True, {}))]
    >>> [(r["solve_cpu_s"], r["met"], r["passed"], r["failures"], r["cpu_s_by_seed"]) for r in medians(rows)]
    [(3.0, 0.99, False, {'walker-collision': 1}, [2.0, 9.0, 3.0])]
    """
    import statistics

    out: dict[tuple, dict] = {}
    for r in runs:
        out.setdefault((r["sweep"], r["tables"], r["keyframes"]), []).append(r)
    sizes = []
    for rows in out.values():
        record = {k: v for k, v in rows[0].items() if k != "seed"}
        for key in ("solve_cpu_s", "solve_wall_s", "peak_mb", "beside_cpu_s", "beside_peak_mb", "compile_cpu_s",
                    "iterations", "animate_s", "check_s"):
            if all(key in r for r in rows):
                record[key] = statistics.median(r[key] for r in rows)
        record["met"] = min(r["met"] for r in rows)
        record["collisions"] = max(r["collisions"] for r in rows)
        if all("passed" in r for r in rows):
            record["passed"] = all(r["passed"] for r in rows)
            failures: dict[str, int] = {}
            for r in rows:
                for kind, n in r.get("failures", {}).items():
                    failures[kind] = failures.get(kind, 0) + n
            record["failures"] = failures
        record["seeds"] = len(rows)
        record["cpu_s_by_seed"] = [r["solve_cpu_s"] for r in rows]
        sizes.append(record)
    return sizes


def report(sizes: list[dict], fits: dict) -> None:
    """The table of each size (its seeds' medians) and the fitted exponents, printed."""
    print(f"{'sweep':10s} {'tables':>6s} {'kf':>3s} {'inst':>5s} {'constr':>7s} {'CPU s':>7s} {'wall s':>7s} "
          f"{'MB':>6s} {'MB/1k':>6s} {'met':>7s} {'coll':>4s} {'check':>6s} {'s/table':>7s}")
    for r in sizes:
        print(f"{r['sweep']:10s} {r['tables']:6d} {r['keyframes']:3d} {r['instances']:5d} {r['constraints']:7d} "
              f"{r['solve_cpu_s']:7.1f} {r.get('solve_wall_s', float('nan')):7.1f} {r['peak_mb']:6.0f} "
              f"{1000 * r['peak_mb'] / r['constraints']:6.1f} "
              f"{r['met']:7.1%} {r['collisions']:4d} "
              f"{('pass' if r.get('passed') else 'FAIL') if 'passed' in r else '-':>6s} "
              f"{r['solve_cpu_s'] / r['tables']:7.2f}")
    for sweep, f in fits.items():
        print(f"{sweep}: " + ", ".join(f"{k} ^{v}" for k, v in f.items()))


SURROUNDED_FROM = 4  # tables from which a dinner service's tables have neighbours round them (fitted apart)


def fitted(sizes: list[dict]) -> dict:
    """The exponents of CPU time and peak memory against instances (or keyframes) and constraints, per sweep; for
    the instance sweep also over the sizes of at least :data:`SURROUNDED_FROM` tables (``instances_surrounded``):
    a table alone or beside one other has nobody round it to keep clear of and meets early (3-seed medians at 10
    keyframes: 1.1 CPU s a table at 1 table, 1.5 at 2, then 2.4-3.4 from 4 on), so the whole sweep's exponent
    mixes how crowded a table is with how many there are. The time's exponent against constraints is also split into
    the iterations' and the CPU seconds per iteration's (their sum, as the logarithms add): whether a larger snippet
    costs more because it needs more iterations or because each costs more."""
    fits = {}
    for name, sweep, x, least in (("instances", "instances", "instances", 1),
                                  ("keyframes", "keyframes", "keyframes", 1),
                                  ("instances_surrounded", "instances", "instances", SURROUNDED_FROM)):
        rows = [r for r in sizes if r["sweep"] == sweep and r["tables"] >= least]
        if len(rows) >= 2:
            fits[name] = {"time_vs_" + x: round(fit([r[x] for r in rows], [r["solve_cpu_s"] for r in rows]), 2),
                          "memory_vs_" + x: round(fit([r[x] for r in rows], [r["peak_mb"] for r in rows]), 2),
                          "time_vs_constraints": round(fit([r["constraints"] for r in rows],
                                                           [r["solve_cpu_s"] for r in rows]), 2),
                          # the wall's too: where a second core takes some of the work (solver.beside), less
                          **({"wall_vs_constraints": round(fit([r["constraints"] for r in rows],
                                                               [r["solve_wall_s"] for r in rows]), 2)}
                             if all("solve_wall_s" in r for r in rows) else {}),
                          "memory_vs_constraints": round(fit([r["constraints"] for r in rows],
                                                             [r["peak_mb"] for r in rows]), 2)}
            if all(r.get("iterations") for r in rows):  # the time's exponent, split: how many iterations, how dear
                fits[name]["iterations_vs_constraints"] = round(fit([r["constraints"] for r in rows],
                                                                    [r["iterations"] for r in rows]), 2)
                fits[name]["cpu_per_iteration_vs_constraints"] = round(
                    fit([r["constraints"] for r in rows], [r["solve_cpu_s"] / r["iterations"] for r in rows]), 2)
    return fits


def write(record: dict, out: Path, plot_path: str | None) -> None:
    """The record as JSON at ``out``, and its sizes plotted at ``plot_path`` (none: no plot)."""
    out.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {out}")
    if plot_path:
        plot(record["sizes"], Path(plot_path))
        print(f"wrote {plot_path}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--one", nargs=2, type=int, metavar=("TABLES", "KEYFRAMES"), help=argparse.SUPPRESS)
    parser.add_argument("--check", choices=("all", "target", "none"), default="all",
                        help="which runs are animated and checked (default: all)")
    parser.add_argument("--reuse", nargs="*", default=[],
                        help="files of records a `--one` run printed at this commit: those sizes are not run again")
    parser.add_argument("--options", type=json.loads, default=None, help=argparse.SUPPRESS)  # with --one
    parser.add_argument("--seeds", type=int, default=1,
                        help="solver seeds 0..N-1 at each size of the two sweeps (default 1; the target: seed 0); "
                             "the table, the fits and the plot take each size's median")
    parser.add_argument("--seed", type=int, default=0, help=argparse.SUPPRESS)  # with --one
    parser.add_argument("--refit", metavar="FILE",
                        help="run nothing: fit, tabulate and plot the runs a saved record (--out's) holds, and write "
                             "the record again with them")
    parser.add_argument("--quick", action="store_true", help="only the smaller sizes (up to 4 tables, 10 keyframes)")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "scale.json"))
    parser.add_argument("--plot", default=str(ROOT / "docs" / "images" / "scale.png"))
    args = parser.parse_args()
    if args.one:  # a child: one run, its record on stdout
        print(json.dumps(one(*args.one, check=args.check != "none", options=args.options, seed=args.seed)))
        return 0
    if args.refit:
        record = json.loads(Path(args.refit).read_text(encoding="utf-8"))
        record["sizes"] = medians(record["runs"])
        record["fits"] = fitted(record["sizes"])
        report(record["sizes"], record["fits"])
        write(record, Path(args.refit), args.plot)
        return 0
    plan = [("instances", t, INSTANCES_AT) for t in INSTANCES] + \
           [("keyframes", KEYFRAMES_TABLES, k) for k in KEYFRAMES] + [("target", *TARGET)]
    if args.quick:
        plan = [(s, t, k) for s, t, k in plan if t <= 4 and k <= 10] or [("instances", 1, 5), ("instances", 2, 5)]
    started = time.perf_counter()
    runs, done = [], {}
    for sweep, tables, keyframes in plan:
        for path in args.reuse:  # (read when a size is due: a run made beside this one may have ended since)
            lines = Path(path).read_text(encoding="utf-8").strip().splitlines() if Path(path).exists() else []
            if lines:
                record = json.loads(lines[-1])
                done.setdefault((record["tables"], record["keyframes"], record.get("seed", 0)), record)
        for seed in range(1 if sweep == "target" else max(args.seeds, 1)):
            if (tables, keyframes, seed) not in done:
                checked = args.check == "all" or args.check == "target" and sweep == "target"
                command = [sys.executable, __file__, "--one", str(tables), str(keyframes), "--seed", str(seed)] + \
                    ([] if checked else ["--check", "none"])
                output = subprocess.run(command, check=True, capture_output=True, text=True).stdout
                done[(tables, keyframes, seed)] = json.loads(output.strip().splitlines()[-1])
            runs.append({"sweep": sweep, "seed": seed, **done[(tables, keyframes, seed)]})
            r = runs[-1]
            print(f"  {sweep:9s} {tables:2d} tables {keyframes:2d} keyframes seed {seed}: {r['constraints']:5d} "
                  f"constraints, {r['solve_cpu_s']:6.1f} CPU s, {r.get('solve_wall_s', float('nan')):6.1f} s, "
                  f"{r['peak_mb']:6.0f} MB, met {r['met']:.1%}, "
                  f"{r['collisions']} collisions" + (f", check {'pass' if r['passed'] else r['failures']}"
                                                     if "passed" in r else ""), file=sys.stderr, flush=True)
    sizes = medians(runs)
    fits = fitted(sizes)
    report(sizes, fits)
    load = os.getloadavg()
    record = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
              "load_average": [round(x, 2) for x in load], "seconds": round(time.perf_counter() - started),
              "seeds": max(args.seeds, 1), "runs": runs, "sizes": sizes, "fits": fits}
    write(record, Path(args.out), args.plot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
