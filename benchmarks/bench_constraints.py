"""Benchmark: template evaluations per second, vectorised closures against a per-state Python loop.

A 20-keyframe restaurant snippet is built here (three tables, six seated customers, a waiter and a
waitress going from table to table, carrying menus, plates and a bottle and putting them down),
compiled with ``specs/restaurant.yaml``, and evaluated for a batch of random states:

- vectorised: every :class:`~constraints.compiler.ConstraintGroup` evaluates its costs for the
  whole batch at once (the solver's path);
- loop: :class:`~constraints.reference.ReferenceEvaluator` in plain Python, one state at a time.

One template evaluation is one constraint instance in one state. numpy's thread pools are pinned to
one thread and the process to one core, so the figures are single-core figures.

Run with ``make bench-constraints`` (``make bench`` runs it with the solver's benchmark; see also
``python benchmarks/bench_constraints.py --help``); the figures go to
``benchmarks/results/constraints.json``. Not part of the test suite.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS",
                  "VECLIB_MAXIMUM_THREADS", "BLIS_NUM_THREADS"):
    os.environ[_variable] = "1"  # before numpy is imported: its pools read these once

import argparse  # noqa: E402
import collections  # noqa: E402
import ctypes  # noqa: E402
import ctypes.util  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from constraints.compiler import CompiledConstraints, StateBatch, compile_constraints  # noqa: E402
from constraints.reference import ReferenceEvaluator  # noqa: E402
from dsl.spec import load_spec  # noqa: E402
from snippet.model import KeyframeDescription  # noqa: E402

TABLES = 3
FRAMES = 20
TARGET_RATE = 1e7  # issue 2, deliverable 9
TARGET_RATIO = 50.0


def restaurant_snippet(frames: int = FRAMES, tables: int = TABLES) -> list[KeyframeDescription]:
    """A dinner service in ``frames`` keyframes.

    Each table has two chairs, two seated customers who talk and look at what is in front of them, a
    plate and a wine glass per customer on the table. The waiter and the waitress each visit the
    tables in turn in four steps: walk up next to the table carrying something (menus, then food
    plates, then the bottle), stand on its side and talk to a customer, put the item down (it lies
    on the table: an implicit "in contact with" follows), and look at the customer while he orders.
    """
    staff = [("waiter", "waiter"), ("waitress", "waitress")]
    keyframes = []
    for k in range(frames):
        nodes: list[tuple[str, str]] = []
        edges: list[tuple[str, str, str]] = []
        held: dict[str, str] = {}  # item -> holder
        # the staff's cycle: which table, which step, what they carry
        visits = {}
        for s, (staff_id, _) in enumerate(staff):
            step = (k + 2 * s) % 4
            table = ((k + 2 * s) // 4 + s) % tables
            carried = ("menu", "food", "bottle")[((k + 2 * s) // 4) % 3]
            visits[staff_id] = (table, step, carried)
        for t in range(tables):
            table_id = f"table{t}"
            nodes.append((table_id, "table"))
            for seat in range(2):
                chair, customer = f"chair{t}_{seat}", f"customer{t}_{seat}"
                plate, glass = f"plate{t}_{seat}", f"glass{t}_{seat}"
                nodes += [(chair, "chair"), (customer, "customer"), (plate, "plate"), (glass, "wine glass")]
                edges += [(customer, chair, "sit on"), (customer, table_id, "on the side of"),
                          (chair, table_id, "next to"), (customer, customer, "sitting"),
                          (plate, table_id, "above"), (glass, table_id, "above"),
                          (plate, customer, "belong"), (glass, customer, "belong"),
                          (customer, f"customer{t}_{1 - seat}", "talk to" if (k + seat) % 3 else "look at")]
                if (k + t + seat) % 4 == 0:
                    edges.append((customer, glass, "look at"))
                    edges.append((customer, customer, "drinking"))
                elif (k + t + seat) % 4 == 1:
                    edges.append((customer, plate, "look at"))
                    edges.append((customer, customer, "eating"))
        for staff_id, category in staff:
            nodes.append((staff_id, category))
            table, step, carried = visits[staff_id]
            table_id = f"table{table}"
            customer = f"customer{table}_{step % 2}"
            item = f"{carried}_{staff_id}"
            nodes.append((item, carried))
            if step == 0:  # walking up with the item
                edges += [(staff_id, table_id, "next to"), (staff_id, staff_id, "walking")]
                held[item] = staff_id
            elif step == 1:  # at the table, talking
                edges += [(staff_id, table_id, "on the side of"), (staff_id, customer, "talk to"),
                          (customer, staff_id, "look at"), (staff_id, staff_id, "standing")]
                held[item] = staff_id
            elif step == 2:  # the item is put down on the table
                edges += [(staff_id, table_id, "on the side of"), (staff_id, item, "look at"),
                          (item, table_id, "above"), (staff_id, staff_id, "standing")]
            else:  # taking the order
                edges += [(staff_id, table_id, "on the side of"), (staff_id, customer, "look at"),
                          (customer, staff_id, "talk to"), (staff_id, staff_id, "standing")]
                if carried == "menu":
                    edges.append((item, table_id, "above"))
        for item, holder in held.items():
            edges.append((holder, item, "hold"))
        keyframes.append(KeyframeDescription.build(nodes, edges))
    return keyframes


def random_states(compiled: CompiledConstraints, batch: int, seed: int) -> np.ndarray:
    """A batch ``(B, F, N, 5)`` of states: positions over the room, heights, yaws and head yaws."""
    rng = np.random.default_rng(seed)
    width, depth = compiled.spec.room_size
    state = compiled.zero_state(batch)
    state[..., 0] = rng.uniform(-width / 2, width / 2, state.shape[:3])
    state[..., 1] = rng.uniform(-depth / 2, depth / 2, state.shape[:3])
    state[..., 2] = rng.uniform(0.0, 1.0, state.shape[:3])
    state[..., 3] = rng.uniform(-np.pi, np.pi, state.shape[:3])
    state[..., 4] = rng.uniform(-np.pi / 2, np.pi / 2, state.shape[:3])
    return state


def vectorised_costs(compiled: CompiledConstraints, state: np.ndarray) -> list[np.ndarray]:
    """Every instance's cost ``(B, M)`` per group, the batch read once for all groups (as
    :meth:`~constraints.compiler.CompiledConstraints.cost` does)."""
    batch = StateBatch(state)
    return [group.costs(batch) for group in compiled.groups]


def group_by_group_costs(compiled: CompiledConstraints, state: np.ndarray) -> list[np.ndarray]:
    """The same, each group gathering its own instances from the raw state array."""
    return [group.costs(state) for group in compiled.groups]


def pin_to_one_core() -> str:
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        pools = "OMP/OpenBLAS/MKL thread variables set to 1 before importing numpy"
    else:
        threadpool_limits(1)
        pools = "threadpoolctl limits and thread variables set to 1"
    if hasattr(os, "sched_setaffinity"):
        core = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {core})
        return f"{pools}; process pinned to CPU {core}"
    return pools


def timed(fn, repeats: int) -> tuple[list[float], float]:
    """Seconds per call over ``repeats`` calls, and the page faults per call."""
    times = []
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return times, (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults) / repeats


def keep_freed_memory() -> bool:
    """Ask glibc's malloc to serve arrays up to 32 MB from its heap and to keep freed heap memory.

    By default it maps large arrays afresh and hands freed memory back to the kernel, so a batch's
    temporaries are page-faulted in again on every evaluation; how often depends on the heap's
    history. A solver's entry point may make the same call. False where there is no glibc.
    """
    try:
        mallopt = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").mallopt
    except (OSError, AttributeError):
        return False
    trim_threshold, mmap_threshold = -1, -3  # M_TRIM_THRESHOLD, M_MMAP_THRESHOLD in <malloc.h>
    return mallopt(mmap_threshold, 32 << 20) == 1 and mallopt(trim_threshold, 1 << 30) == 1


# every venue's own templates (walls, named walls, along/across, overhang, within, lying, between keyframes, item
# tops): a snippet per venue, its keyframes from a file or drawn once from a model (activity, model, spec)
VENUES = [
    ("kitchen", "specs/kitchen.yaml", "examples/cook-onion-soup.json"),
    ("reception", "specs/reception.yaml", "examples/front-desk-reception.json"),
    ("barber shop", "specs/barber.yaml", "examples/barber-service.json"),
    ("presentation room", "specs/presentation.yaml", "examples/presentation.json"),
    ("hospital bay", "examples/venues/hospital-bay.yaml", "tests/data/hospital-bay-rounds.json"),
    ("walk-in clinic", "examples/venues/clinic-waiting-room.yaml",
     ("check in and wait", "examples/venues/models/clinic.pt")),
    ("cocktail bar", "examples/venues/cocktail-bar.yaml", ("order a drink", "examples/venues/models/bar.pt")),
    ("L-shaped bar", "examples/venues/l-shaped-bar.yaml", ("order a drink", "examples/venues/models/bar.pt")),
]


def venue_keyframes(spec_path: str, source) -> list[KeyframeDescription]:
    """A venue's keyframes: a snippet file's, or one sample drawn (seed 0) from a model of the venue."""
    if isinstance(source, str):
        from snippet.io import read_snippet

        return list(read_snippet(str(ROOT / source)).keyframes)
    from app.run import draw_keyframes, load_inputs

    activity, model_path = source
    model, _, spec, _ = load_inputs(activity, None, str(ROOT / model_path), None, str(ROOT / spec_path))
    return list(draw_keyframes(model.trained.inference, activity, 0, 20, spec).compiled.keyframes)


def template_rates(states: int, repeats: int, seed: int) -> tuple[list[dict], list[dict]]:
    """Per venue: its constraints, the vectorised evaluations/s of all its groups (the batch read once) and the
    per-state loop's over 50 states; per venue and template (edge, template name): its constraint instances,
    the vectorised evaluations/s of its groups alone (small groups are dominated by the per-call overhead) and
    the largest disagreement with the loop (which must be ~0)."""
    rows, venues = [], []
    for venue, spec_path, source in VENUES:
        spec = load_spec(str(ROOT / spec_path))
        compiled = compile_constraints(spec, venue_keyframes(spec_path, source))
        state = random_states(compiled, states, seed)
        batch = StateBatch(state)
        evaluator = ReferenceEvaluator(compiled)
        loop_states = min(50, states)
        start = time.perf_counter()
        loop = np.asarray([evaluator.costs(state[b]) for b in range(loop_states)])  # (S, M) in constraint order
        loop_seconds = time.perf_counter() - start
        per: dict[tuple[str, str], dict] = {}
        offset = 0  # the groups' instances, concatenated, are the compiled constraints in order (the loop's)
        for group in compiled.groups:
            group.costs(batch)  # warm-up
            seconds = statistics.median(timed(lambda g=group, b=batch: g.costs(b), repeats)[0])
            key = (group.template.edge, group.template.name)
            row = per.setdefault(key, {"venue": venue, "edge": key[0], "template": key[1],
                                       "kind": group.template.kind, "constraints": 0, "seconds": 0.0,
                                       "disagreement": 0.0, "columns": []})
            members = list(range(offset, offset + len(group.instances)))
            offset += len(members)
            vector = group.costs(StateBatch(state[:loop_states]))
            row["disagreement"] = max(row["disagreement"], float(np.max(np.abs(vector - loop[:, members]))))
            row["constraints"] += len(members)
            row["seconds"] += seconds
            row["columns"] += members
        total = len(compiled.constraints)
        whole = statistics.median(timed(lambda c=compiled, x=state: [g.costs(StateBatch(x)) for g in c.groups],
                                        repeats)[0])
        venues.append({"venue": venue, "spec": spec_path, "keyframes": compiled.n_frames, "constraints": total,
                       "evaluations_per_second": states * total / whole,
                       "loop_evaluations_per_second": loop_states * total / loop_seconds,
                       "ratio": (states * total / whole) / (loop_states * total / loop_seconds)})
        for row in per.values():
            row.pop("columns")
            row["evaluations_per_second"] = states * row["constraints"] / row.pop("seconds")
            rows.append(row)
    return venues, rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--states", type=int, default=1000, help="batch size of the vectorised run (1000)")
    parser.add_argument("--loop-states", type=int, default=None,
                        help="states the per-state Python loop evaluates (default: all of them)")
    parser.add_argument("--repeats", type=int, default=7, help="timed repeats of the vectorised run (7)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--spec", default=str(ROOT / "specs" / "restaurant.yaml"))
    parser.add_argument("--output", default=str(ROOT / "benchmarks" / "results" / "constraints.json"))
    parser.add_argument("--profile", action="store_true", help="print a cProfile of the vectorised run")
    parser.add_argument("--no-venues", action="store_true", help="skip the per-template rates of the other venues")
    args = parser.parse_args(argv)

    pinning = pin_to_one_core()
    spec = load_spec(args.spec)
    keyframes = restaurant_snippet()
    compiled = compile_constraints(spec, keyframes)
    constraints = compiled.constraints
    n_constraints = len(constraints)
    state = random_states(compiled, args.states, args.seed)

    if args.profile:
        import cProfile
        import pstats
        profiler = cProfile.Profile()
        profiler.runcall(lambda: [vectorised_costs(compiled, state) for _ in range(3)])
        pstats.Stats(profiler).sort_stats("tottime").print_stats(25)

    evaluations = args.states * n_constraints
    vectorised_costs(compiled, state)  # warm-up: caches, first-touch allocations
    vector_times, vector_faults = timed(lambda: vectorised_costs(compiled, state), args.repeats)
    vector_seconds = statistics.median(vector_times)
    vector_rate = evaluations / vector_seconds
    total_times, total_faults = timed(lambda: compiled.cost(state), args.repeats)
    total_rate = evaluations / statistics.median(total_times)
    group_times, group_faults = timed(lambda: group_by_group_costs(compiled, state), args.repeats)
    group_rate = evaluations / statistics.median(group_times)

    evaluator = ReferenceEvaluator(compiled)
    loop_states = args.states if args.loop_states is None else min(args.loop_states, args.states)
    start = time.perf_counter()
    loop_costs = [evaluator.costs(state[b]) for b in range(loop_states)]
    loop_seconds = time.perf_counter() - start
    loop_rate = loop_states * n_constraints / loop_seconds

    # the two must agree, or the comparison means nothing
    vector_costs = np.concatenate(vectorised_costs(compiled, state[:loop_states]), axis=1)
    disagreement = float(np.max(np.abs(vector_costs - np.asarray(loop_costs))))

    # the same vectorised run once malloc keeps its memory: what the page faults above cost
    tuned = keep_freed_memory()
    if tuned:
        vectorised_costs(compiled, state)
        tuned_times, tuned_faults = timed(lambda: vectorised_costs(compiled, state), args.repeats)
        tuned_rate = evaluations / statistics.median(tuned_times)

    venues, templates = ([], []) if args.no_venues else template_rates(min(args.states, 200), args.repeats, args.seed)

    ratio = vector_rate / loop_rate
    kinds = collections.Counter(c.kind for c in constraints)
    edges = collections.Counter(c.edge + (f" ({c.implicit})" if c.implicit else "") for c in constraints)
    result = {
        "command": "make bench-constraints",
        "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine(),
                    "python": platform.python_version(), "numpy": np.__version__, "pinning": pinning,
                    "load_average": [round(x, 2) for x in os.getloadavg()]},  # other work on the machine
        "snippet": {"keyframes": len(keyframes), "instances": len(compiled.instances),
                    "constraints": n_constraints, "groups": len(compiled.groups),
                    "attachments": len(compiled.attachments), "kinds": dict(kinds),
                    "edges": dict(sorted(edges.items()))},
        "vectorised": {"states": args.states, "evaluations": evaluations,
                       "seconds_median": vector_seconds, "seconds_best": min(vector_times),
                       "repeats": args.repeats, "evaluations_per_second": vector_rate,
                       "page_faults_per_run": vector_faults},
        "total_cost": {"seconds_median": statistics.median(total_times), "seconds_best": min(total_times),
                       "evaluations_per_second": total_rate, "page_faults_per_run": total_faults},
        "group_by_group": {"seconds_median": statistics.median(group_times), "seconds_best": min(group_times),
                           "evaluations_per_second": group_rate, "page_faults_per_run": group_faults},
        "vectorised_malloc_keeps_memory": None if not tuned else {
            "seconds_median": statistics.median(tuned_times), "seconds_best": min(tuned_times),
            "evaluations_per_second": tuned_rate, "page_faults_per_run": tuned_faults},
        "loop": {"states": loop_states, "evaluations": loop_states * n_constraints, "seconds": loop_seconds,
                 "evaluations_per_second": loop_rate},
        "ratio": ratio,
        "max_abs_disagreement": disagreement,
        "templates": {"states": min(args.states, 200), "loop_states": 50,
                      "note": "each venue's snippet (a file, or drawn once from its model at seed 0), compiled with "
                              "its spec; per venue: vectorised and per-state loop evaluations/s; per template: the "
                              "vectorised evaluations/s of its groups alone and the largest disagreement with the "
                              "loop",
                      "venues": venues, "rows": templates},
        "targets": {"evaluations_per_second": TARGET_RATE, "ratio": TARGET_RATIO,
                    "met": bool(vector_rate >= TARGET_RATE and ratio >= TARGET_RATIO)},
    }
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")

    print(f"restaurant snippet: {len(keyframes)} keyframes, {len(compiled.instances)} instances, "
          f"{n_constraints} constraint instances in {len(compiled.groups)} groups "
          f"({kinds['position']} position, {kinds['orientation']} orientation), "
          f"{len(compiled.attachments)} attachments")
    print(f"one core: {pinning}")
    print()
    rows = [("vectorised closures", args.states, vector_seconds, min(vector_times), vector_rate, vector_faults),
            ("  compiled.cost (total)", args.states, statistics.median(total_times), min(total_times), total_rate,
             total_faults),
            ("  group by group", args.states, statistics.median(group_times), min(group_times), group_rate,
             group_faults)]
    if tuned:
        rows.append(("  malloc keeps memory", args.states, statistics.median(tuned_times), min(tuned_times),
                     tuned_rate, tuned_faults))
    rows.append(("per-state Python loop", loop_states, loop_seconds, loop_seconds, loop_rate, None))
    print(f"{'evaluator':<26}{'states':>8}{'median s':>10}{'best s':>10}{'evaluations/s':>16}{'page faults':>13}")
    for name, states, seconds, best, rate, faults in rows:
        shown = "" if faults is None else f"{faults:.0f}"
        print(f"{name:<26}{states:>8}{seconds:>10.4f}{best:>10.4f}{rate:>16.3e}{shown:>13}")
    print(f"{'ratio (vectorised / loop)':<26}{'':>8}{'':>10}{'':>10}{ratio:>15.1f}x")
    print("(evaluations/s from the median of the timed repeats; the loop runs once; page faults per run)")
    print()
    print(f"targets: >= {TARGET_RATE:.0e} evaluations/s: {'met' if vector_rate >= TARGET_RATE else 'MISSED'}; "
          f">= {TARGET_RATIO:.0f}x the loop: {'met' if ratio >= TARGET_RATIO else 'MISSED'}; "
          f"largest disagreement {disagreement:.1e}")
    if templates:
        print()
        print(f"{'venue':<18}{'constraints':>12}{'vectorised/s':>14}{'loop/s':>10}{'ratio':>8}")
        for row in venues:
            print(f"{row['venue']:<18}{row['constraints']:>12}{row['evaluations_per_second']:>14.2e}"
                  f"{row['loop_evaluations_per_second']:>10.2e}{row['ratio']:>7.0f}x")
        print()
        print(f"{'venue':<18}{'edge / template':<52}{'n':>6}{'evals/s':>11}{'disagree':>10}")
        for row in templates:
            name = f"{row['edge']} / {row['template']}"[:50]
            print(f"{row['venue']:<18}{name:<52}{row['constraints']:>6}{row['evaluations_per_second']:>11.2e}"
                  f"{row['disagreement']:>10.1e}")
    print(f"written to {output.relative_to(ROOT) if output.is_relative_to(ROOT) else output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
