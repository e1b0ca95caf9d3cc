"""Benchmark the instantiation backends over the reference problems (run by `make bench-solver`).

For every reference problem (examples/*.json with a shipped spec), every backend, two-stage and
one-stage, and five seeds: the fraction of constraints satisfied, collisions, final cost, wall and CPU
time, iterations, time per iteration and proposals (evaluated states) per second; two-stage anneal
against the one-stage ablation. Then, side by side: scipy's dual_annealing over the same cost, stopped
at the wall time anneal took, and the time anneal needs to reach the best final cost of any scipy
backend (its traces end with the returned, polished state). Prints a table and writes
benchmarks/results/solver.json. Measures; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core
    os.environ.setdefault(_name, "1")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from constraints.compiler import compile_constraints  # noqa: E402
from dsl.spec import load_spec  # noqa: E402
from snippet.io import read_snippet  # noqa: E402
from snippet.resources import reference_problems  # noqa: E402
from solver.pipeline import DEFAULT_ITERATIONS, instantiate  # noqa: E402

BUDGETS = {"anneal": DEFAULT_ITERATIONS, "basinhopping": 30, "dual_annealing": 60}  # iterations (hops)


def run(compiled, backend, stages, seed, iterations, deadline=None):
    started = time.perf_counter()
    cpu = time.process_time()
    trace = []  # (seconds, best cost under the final objective)

    def callback(progress):
        now = time.perf_counter() - started
        if progress.stage == "3d":
            trace.append((now, progress.best))
        return deadline is not None and now >= deadline

    result = instantiate(compiled, backend=backend, stages=stages, seed=seed, iterations=iterations,
                         callback=callback)
    seconds = time.perf_counter() - started
    trace.append((seconds, result.fun))  # the returned state, after the final polish
    return result, seconds, time.process_time() - cpu, trace


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--problems", nargs="*", help="names of reference problems (default: all)")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "solver.json"))
    args = parser.parse_args()
    problems = [p for p in reference_problems() if not args.problems or p.name in args.problems]
    rows, comparisons, stage_comparisons = [], [], []
    for problem in problems:
        compiled = compile_constraints(load_spec(problem.spec), read_snippet(problem.keyframes).keyframes)
        anneal_times, anneal_traces, anneal_rows = [], [], {}
        scipy_best = {}
        for backend in ("anneal", "basinhopping"):
            for stages in (2, 1):
                runs = []
                for seed in range(args.seeds):
                    result, seconds, cpu, trace = run(compiled, backend, stages, seed, BUDGETS[backend])
                    runs.append((result, seconds, cpu))
                    if backend == "anneal" and stages == 2:
                        anneal_times.append(seconds)
                        anneal_traces.append(trace)
                    if backend != "anneal":
                        scipy_best.setdefault(f"{backend}, {stages}-stage", []).append((result.fun, seconds))
                rows.append(summarise(problem.name, backend, stages, runs))
                print(format_row(rows[-1]), flush=True)
                if backend == "anneal":
                    anneal_rows[stages] = rows[-1]
        stage_comparisons.append(two_against_one(problem.name, anneal_rows[2], anneal_rows[1]))
        print("   ", stage_comparisons[-1], flush=True)
        # dual_annealing over the same cost, stopped at anneal's median wall time
        deadline = statistics.median(anneal_times)
        runs = []
        for seed in range(args.seeds):
            result, seconds, cpu, _ = run(compiled, "dual_annealing", 1, seed, BUDGETS["dual_annealing"], deadline)
            runs.append((result, seconds, cpu))
            scipy_best.setdefault("dual_annealing (same time), 1-stage", []).append((result.fun, seconds))
        rows.append(summarise(problem.name, "dual_annealing (same time)", 1, runs))
        print(format_row(rows[-1]), flush=True)
        # time for two-stage anneal to reach the median final cost of the best scipy configuration
        target_backend, target, scipy_seconds = min(
            ((name, statistics.median(c for c, _ in runs), statistics.median(t for _, t in runs))
             for name, runs in scipy_best.items()), key=lambda x: x[1])
        # a run that never reaches it counts as never (infinitely late) in the median
        reach = [next((t for t, c in trace if c <= target), math.inf) for trace in anneal_traces]
        to_reach = statistics.median(reach)
        comparisons.append({
            "problem": problem.name, "best_scipy_backend": target_backend, "best_scipy_median_cost": target,
            "scipy_median_seconds": scipy_seconds,
            "anneal_reached": f"{sum(t < math.inf for t in reach)}/{len(reach)}",
            "anneal_median_seconds_to_reach": to_reach if to_reach < math.inf else None,
            "speedup": scipy_seconds / to_reach if to_reach < math.inf else None,
        })
        print("   ", comparisons[-1], flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"seeds": args.seeds, "budgets": BUDGETS, "rows": rows,
                                          "two_stage_vs_one_stage": stage_comparisons,
                                          "anneal_vs_scipy": comparisons}, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


def two_against_one(problem, two, one):
    """Two-stage anneal against the one-stage ablation at the same budget. What a user sees decides, in
    this order: constraints satisfied (median over the seeds, then the worst seed), collisions (the
    worst seed), then how soon the run ends (both stop once everything is met). Final costs are
    reported but do not decide: below the tolerances they are residues, not unmet constraints."""
    def key(r):
        return r["median_satisfied"], r["min_satisfied"], -max(r["collisions"]), -r["median_seconds"]

    verdict = "better" if key(two) > key(one) else "worse" if key(two) < key(one) else "equal"
    return {"problem": problem, "two_stage_satisfied": two["median_satisfied"], "one_stage_satisfied":
            one["median_satisfied"], "two_stage_cost": two["median_cost"], "one_stage_cost": one["median_cost"],
            "two_stage_min_satisfied": two["min_satisfied"], "one_stage_min_satisfied": one["min_satisfied"],
            "two_stage_seconds": two["median_seconds"], "one_stage_seconds": one["median_seconds"],
            "two_stage": verdict}


def summarise(problem, backend, stages, runs):
    fractions = [r.satisfied / max(r.total, 1) for r, _, _ in runs]
    seconds = [s for _, s, _ in runs]
    return {
        "problem": problem, "backend": backend, "stages": stages,
        "median_satisfied": statistics.median(fractions), "min_satisfied": min(fractions),
        "collisions": [len(r.collisions) for r, _, _ in runs],
        "median_cost": statistics.median(r.fun for r, _, _ in runs),
        "median_seconds": statistics.median(seconds),
        "median_cpu_seconds": statistics.median(cpu for _, _, cpu in runs),
        "median_iterations": statistics.median(r.nit for r, _, _ in runs),
        "median_ms_per_iteration": statistics.median(1e3 * s / max(r.nit, 1) for r, s, _ in runs),
        "proposals_per_second": statistics.median(r.nfev / s for r, s, _ in runs),
    }


def format_row(r):
    return (f"{r['problem']:<22} {r['backend']:<27} {r['stages']}  satisfied {r['median_satisfied']:6.1%} "
            f"(min {r['min_satisfied']:6.1%})  collisions {max(r['collisions'])}  cost {r['median_cost']:7.3f}  "
            f"{r['median_seconds']:6.2f} s (cpu {r['median_cpu_seconds']:5.2f})  {r['median_iterations']:6.0f} it  "
            f"{r['median_ms_per_iteration']:5.2f} ms/it  {r['proposals_per_second']:9.0f} proposals/s")


if __name__ == "__main__":
    sys.exit(main())
