"""How often the output passes the independent check (run by `make bench-plausibility`).

Three sets, each judged by ``app.check.check_snippet`` (shapely; it shares no geometry code with the costs):

- generated snippets: what ``snippet run --activity LABEL --seed S`` makes, for the six paper labels and
  cook onion soup and prepare cake, seeds 0..N-1 (``--seeds``), without the pictures: the same draws,
  the same solver budget and the same animation as the run;
- the reference problems (``examples/*.json``), seeds 0..4;
- crowded scenes made here: a table set for six and one set for eight with two waiters, a dinner for four
  with each customer's food on their plate, and a counter with twelve items beside a chef.

For each run: whether it passes (nothing over 1 cm at the keyframes or in the animation, no support or
description failure, walker clearance never below 0), the failures per kind, the solver's constraints met,
the draws the rules refused, and the seconds spent solving, animating and checking. Prints a table and
writes benchmarks/results/plausibility.json. Measures; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import Counter
from pathlib import Path

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core
    os.environ.setdefault(_name, "1")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from app.animation import animate  # noqa: E402
from app.check import KINDS, check_snippet  # noqa: E402
from app.run import draw_keyframes, instantiate_keyframes, load_inputs  # noqa: E402
from constraints.compiler import check_descriptions, compile_constraints  # noqa: E402
from dsl.spec import load_spec  # noqa: E402
from snippet.errors import UserError  # noqa: E402
from snippet.io import dumps, read_snippet, snippet_from_dict, snippet_to_dict  # noqa: E402
from snippet.model import KeyframeDescription, Snippet  # noqa: E402
from snippet.resources import reference_problems, shipped_spec  # noqa: E402
from solver.pipeline import DEFAULT_ITERATIONS, instantiate  # noqa: E402

LABELS = ("take orders", "serve food", "serve wine", "front desk reception", "barber service", "presentation",
          "cook onion soup", "prepare cake")


def table_for(n: int, waiters: int = 2) -> Snippet:
    """One keyframe: n customers seated at one table with a plate each, and waiters at the table."""
    nodes = [("table", "table")]
    edges = []
    for i in range(1, n + 1):
        nodes += [(f"chair{i}", "chair"), (f"customer{i}", "customer"), (f"plate{i}", "plate")]
        edges += [(f"customer{i}", f"chair{i}", "sit on"), (f"customer{i}", f"customer{i}", "sitting"),
                  (f"customer{i}", "table", "on the side of"), (f"plate{i}", "table", "above")]
    for j in range(1, waiters + 1):
        nodes.append((f"waiter{j}", "waiter"))
        edges += [(f"waiter{j}", f"waiter{j}", "standing"), (f"waiter{j}", "table", "on the side of"),
                  (f"waiter{j}", f"customer{j}", "talk to")]
    return Snippet("serve food", "restaurant", (KeyframeDescription.build(nodes, edges),))


def dinner_for(n: int) -> Snippet:
    """One keyframe: n customers seated at one table, each with their food on their plate, and a waiter."""
    nodes = [("table", "table"), ("waiter", "waiter")]
    edges = [("waiter", "waiter", "standing"), ("waiter", "table", "on the side of")]
    for i in range(1, n + 1):
        nodes += [(f"chair{i}", "chair"), (f"customer{i}", "customer"), (f"plate{i}", "plate"), (f"food{i}", "food")]
        edges += [(f"customer{i}", f"chair{i}", "sit on"), (f"customer{i}", f"customer{i}", "sitting"),
                  (f"customer{i}", "table", "on the side of"), (f"plate{i}", "table", "above"),
                  (f"plate{i}", f"customer{i}", "belong"), (f"food{i}", f"plate{i}", "above")]
    return Snippet("serve food", "restaurant", (KeyframeDescription.build(nodes, edges),))


def counter_with(n: int) -> Snippet:
    """One keyframe: n items on one counter (onions, tomatoes and two dishes) and a chef beside it."""
    nodes = [("counter", "counter"), ("chef", "chef")]
    edges = [("chef", "counter", "next to"), ("chef", "counter", "look at")]
    kinds = ["dish", "dish"] + ["onion", "tomato"] * n
    for i in range(1, n + 1):
        nodes.append((f"item{i}", kinds[i - 1]))
        edges.append((f"item{i}", "counter", "above"))
    return Snippet("cook onion soup", "kitchen", (KeyframeDescription.build(nodes, edges),))


CROWDED = {"table for 6, 2 waiters": (table_for(6), "restaurant"),
           "table for 8, 2 waiters": (table_for(8), "restaurant"),
           "dinner for 4, food on plates": (dinner_for(4), "restaurant"),
           "counter with 12 items": (counter_with(12), "kitchen")}


def judge(snippet: Snippet, spec) -> tuple[dict, float, float]:
    """The verdict on ``snippet`` as written to snippet.json (rounded as the run rounds it)."""
    posed = snippet_from_dict(json.loads(dumps(snippet_to_dict(snippet))), "snippet.json")
    started = time.perf_counter()
    motion = animate(posed, spec)
    animated = time.perf_counter() - started
    verdict = check_snippet(posed, spec, motion)
    return verdict.to_dict(), animated, time.perf_counter() - started - animated


def _nonzero(counts: dict) -> str:
    return ", ".join(f"{kind} {n}" for kind, n in counts.items() if n)


def row(name: str, seed: int, verdict: dict, result, **extra) -> dict:
    return {"set": name, "seed": seed, "passed": verdict["passed"],
            "counts": {k: n for k, n in verdict["counts"].items() if n},
            "worst": [f"{f['kind']} {' / '.join(f['instances'])}" for f in verdict["failures"][:3]],
            "constraints": [result.satisfied, result.total], **extra}


def generated(seeds: int, iterations: int, labels=LABELS) -> list[dict]:
    out = []
    for label in labels:
        model, _, spec, _ = load_inputs(label, None, None, None)
        for seed in range(seeds):
            try:
                drawn = draw_keyframes(model.trained.inference, label, seed, 20, spec)
            except UserError as error:
                out.append({"set": label, "seed": seed, "passed": False, "error": str(error)})
                continue
            started = time.perf_counter()
            result = instantiate_keyframes(drawn.compiled, seed, iterations, label, "bench", quiet=True)
            solved = time.perf_counter() - started
            verdict, animated, checked = judge(result.snippet, spec)
            out.append(row(label, seed, verdict, result, draws=len(drawn.rejected) + 1, solve_s=round(solved, 2),
                           animate_s=round(animated, 2), check_s=round(checked, 2),
                           keyframes=len(result.snippet.keyframes)))
            print(f"  {label} seed {seed}: {_nonzero(verdict['counts']) or 'pass'}", file=sys.stderr)
    return out


def fixed(problems: dict[str, tuple[Snippet, object]], seeds: int, iterations: int) -> list[dict]:
    out = []
    for name, (snippet, spec) in problems.items():
        for seed in range(seeds):
            try:
                compiled = compile_constraints(spec, snippet.keyframes)
                check_descriptions(spec, snippet.keyframes)
            except UserError as error:
                out.append({"set": name, "seed": seed, "passed": False, "error": str(error)})
                continue
            started = time.perf_counter()
            result = instantiate(compiled, seed=seed, iterations=iterations, label=snippet.label)
            solved = time.perf_counter() - started
            verdict, animated, checked = judge(result.snippet, spec)
            out.append(row(name, seed, verdict, result, solve_s=round(solved, 2), animate_s=round(animated, 2),
                           check_s=round(checked, 2), keyframes=len(snippet.keyframes)))
            print(f"  {name} seed {seed}: {_nonzero(verdict['counts']) or 'pass'}", file=sys.stderr)
    return out


def summarise(rows: list[dict]) -> list[dict]:
    sets: dict[str, list[dict]] = {}
    for r in rows:
        sets.setdefault(r["set"], []).append(r)
    out = []
    for name, runs in sets.items():
        counts = Counter()
        for r in runs:
            counts.update(r.get("counts", {}))
        met = [r["constraints"] for r in runs if "constraints" in r]
        out.append({"set": name, "runs": len(runs), "passed": sum(r["passed"] for r in runs),
                    "errors": sum("error" in r for r in runs),
                    "constraints_met": round(sum(m[0] for m in met) / max(sum(m[1] for m in met), 1), 4),
                    "failures": {k: counts[k] for k in KINDS if counts[k]},
                    "solve_s": round(sum(r.get("solve_s", 0) for r in runs) / len(runs), 2),
                    "check_s": round(sum(r.get("check_s", 0) for r in runs) / len(runs), 2)})
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=10, help="seeds per generated label (default 10)")
    parser.add_argument("--reference-seeds", type=int, default=5)
    parser.add_argument("--iterations", type=int, default=DEFAULT_ITERATIONS)
    parser.add_argument("--sets", nargs="*", default=["generated", "reference", "crowded"])
    parser.add_argument("--labels", nargs="*", default=list(LABELS), help="the generated labels (default: all eight)")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "plausibility.json"))
    args = parser.parse_args()
    started = time.perf_counter()
    rows: list[dict] = []
    if "generated" in args.sets:
        rows += generated(args.seeds, args.iterations, args.labels)
    if "reference" in args.sets:
        problems = {f"reference {p.name}": (read_snippet(p.keyframes), load_spec(p.spec)) for p in reference_problems()}
        rows += fixed(problems, args.reference_seeds, args.iterations)
    if "crowded" in args.sets:
        crowded = {name: (snippet, load_spec(shipped_spec(venue))) for name, (snippet, venue) in CROWDED.items()}
        rows += fixed(crowded, args.reference_seeds, args.iterations)
    table = summarise(rows)
    print(f"{'set':32s} {'pass':>9s} {'met':>7s} {'solve s':>8s} {'check s':>8s}  failures")
    for t in table:
        print(f"{t['set']:32s} {t['passed']:>3d} / {t['runs']:<3d} {t['constraints_met']:7.1%} {t['solve_s']:8.2f} "
              f"{t['check_s']:8.2f}  {', '.join(f'{k} {n}' for k, n in t['failures'].items())}"
              + (f"  ({t['errors']} could not run)" if t["errors"] else ""))
    total = sum(t["runs"] for t in table)
    passed = sum(t["passed"] for t in table)
    print(f"all: {passed} of {total} runs pass the check ({passed / max(total, 1):.0%}); "
          f"{time.perf_counter() - started:.0f} s")
    Path(args.out).write_text(json.dumps({"iterations": args.iterations, "seeds": args.seeds,
                                          "reference_seeds": args.reference_seeds, "summary": table, "runs": rows},
                                         indent=2) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
