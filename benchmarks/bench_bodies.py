"""The exported bodies, measured from the .glb (run by `make bench-bodies`).

For each generated snippet (what ``snippet run --activity LABEL --seed S`` makes: the same draws, the same solver
budget, the same animation; a label or two per shipped venue, seeds 0..N-1) the .glb is exported and its
characters' joints are read back from the file's bytes by tests/gltf_tools.py (its own GLB parser, animation
sampling, node hierarchy and skinning: no code shared with the exporter) and judged by tests/bodies.py against the
scene: a sitter's pelvis above its seat's height, the feet above the floor sitting and standing, the part of the
walking time with a foot on the floor, how far a foot slides during a step, the holding hand's distance from the
held item, the lowest joint, the sitters' facing against their chairs; and the lowest vertex of the skinned
meshes at every tenth sample.

Then ``make run``'s snippet (``snippet run --activity "serve food" -o out/serve-food --force``): the run's own
timing of its glb phase and the file's size, and the export timed again here in CPU seconds (best of three).

Prints a table and writes benchmarks/results/bodies.json. Measures; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from app.animation import animate  # noqa: E402
from app.cli import main as cli  # noqa: E402
from app.export import gltf  # noqa: E402
from app.run import draw_keyframes, instantiate_keyframes, load_inputs  # noqa: E402
from dsl.spec import load_spec  # noqa: E402
from snippet.errors import UserError  # noqa: E402
from snippet.io import dumps, read_snippet, snippet_from_dict, snippet_to_dict  # noqa: E402
from snippet.resources import shipped_spec  # noqa: E402
from solver.pipeline import DEFAULT_ITERATIONS  # noqa: E402
from tests.bodies import measure, summary  # noqa: E402
from tests.gltf_tools import Glb  # noqa: E402

LABELS = ("serve food", "take orders", "serve wine", "front desk reception", "barber service", "presentation",
          "cook onion soup")
BOUNDS = {"pelvis": 0.03, "sitting_feet": 0.02, "standing_feet": 0.02, "slide": 0.02, "holding": 0.03}


def cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def lowest_vertex(glb: Glb, animation) -> float:
    low = np.inf
    for character in glb.characters():
        visible = np.flatnonzero(np.asarray(animation.tracks[character].visible, bool))[::10]
        if len(visible):
            low = min(low, float(glb.skinned_vertices(character, visible)[..., 2].min()))
    return low


def generated(labels, seeds: int, iterations: int):
    rows, values = [], {}
    for label in labels:
        model, _, spec, _ = load_inputs(label, None, None, None)
        for seed in range(seeds):
            try:
                drawn = draw_keyframes(model.trained.model, label, seed, 20, spec)
            except UserError as error:
                rows.append({"label": label, "seed": seed, "error": str(error)})
                continue
            result = instantiate_keyframes(drawn.compiled, seed, iterations, label, "bench", quiet=True)
            posed = snippet_from_dict(json.loads(dumps(snippet_to_dict(result.snippet))), "snippet.json")
            animation = animate(posed, spec)
            started = cpu()
            data = gltf.export_glb(posed, spec, animation)
            export_cpu = cpu() - started
            glb = Glb(data)
            judged = measure(glb, animation, spec)
            for name, v in judged.items():
                values.setdefault(name, []).extend(v)
            table = summary(judged)
            row = {"label": label, "seed": seed, "venue": spec.venue, "characters": len(glb.characters()),
                   "samples": len(animation.times), "glb_bytes": len(data), "export_cpu_s": round(export_cpu, 3),
                   "lowest_vertex": round(lowest_vertex(glb, animation), 4), "measures": table}
            rows.append(row)
            worst = {k: table[k].get("worst") for k in BOUNDS}
            print(f"  {label} seed {seed}: {row['characters']} characters, worst {worst}", file=sys.stderr)
    return rows, values


def make_run() -> dict:
    """``make run``'s snippet: the run's glb phase and the file, then the export timed again (CPU, best of three)."""
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "serve-food"
        code = cli(["run", "--activity", "serve food", "-o", str(out), "--force"])
        if code != 0:
            return {"error": f"snippet run exited {code}"}
        report = json.loads((out / "report.json").read_text(encoding="utf-8"))
        size = (out / "snippet.glb").stat().st_size
        snippet = read_snippet(out / "snippet.json")
        spec = load_spec(shipped_spec(snippet.venue))
        animation = animate(snippet, spec)
        times = []
        for _ in range(3):
            started = cpu()
            data = gltf.export_glb(snippet, spec, animation)
            times.append(cpu() - started)
        assert data == (out / "snippet.glb").read_bytes(), "the run's .glb is the export of its snippet.json"
        glb = Glb(data)
        return {"command": 'snippet run --activity "serve food" -o out/serve-food --force',
                "glb_bytes": size, "run_glb_phase_s": report["timings"].get("glb"),
                "export_cpu_s": round(min(times), 3), "characters": len(glb.characters()),
                "animations": len(glb.json["animations"]), "samples": len(animation.times),
                "duration_s": round(float(animation.times[-1]), 2)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--labels", nargs="*", default=list(LABELS))
    parser.add_argument("--seeds", type=int, default=2, help="seeds per label (default 2)")
    parser.add_argument("--iterations", type=int, default=DEFAULT_ITERATIONS)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bodies.json"))
    args = parser.parse_args()
    started = time.perf_counter()
    load = os.getloadavg()
    rows, values = generated(args.labels, args.seeds, args.iterations)
    total = summary(values)
    run = make_run()
    print(f"{'measure':16s} {'count':>7s} {'worst':>8s} {'p95':>8s} {'median':>8s} {'bound':>7s}")
    for name, s in total.items():
        if s["count"]:
            bound = BOUNDS.get(name)
            print(f"{name:16s} {s['count']:7d} {s['worst']:8.4f} {s['p95']:8.4f} {s['median']:8.4f} "
                  f"{'' if bound is None else f'{bound:7.2f}'}")
    ok = [r for r in rows if "error" not in r]
    print(f"lowest skinned vertex: {min(r['lowest_vertex'] for r in ok):.4f} m over {len(ok)} snippets")
    print(f"make run's snippet: {run}")
    Path(args.out).write_text(json.dumps({
        "labels": args.labels, "seeds": args.seeds, "iterations": args.iterations,
        "load_average_at_start": [round(x, 2) for x in load], "wall_s": round(time.perf_counter() - started, 1),
        "bounds": BOUNDS, "summary": total, "make_run": run, "runs": rows}, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
