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

``--picture PATH`` also draws three moments of that snippet from the .glb as a user would see them (the skinned
meshes and the furniture, matplotlib; the README's docs/images/bodies-serve-food.png).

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
from tests.bodies import FOOT_SPEED, measure, summary, swings  # noqa: E402
from tests.gltf_tools import Glb  # noqa: E402

LABELS = ("serve food", "take orders", "serve wine", "front desk reception", "barber service", "presentation",
          "cook onion soup")
BOUNDS = {"pelvis": 0.03, "sitting_feet": 0.02, "standing_feet": 0.02, "slide": 0.02, "holding": 0.03,
          "foot_speed": FOOT_SPEED}  # metres, and foot_speed: times the walker's pace (tests/bodies.py)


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
                drawn = draw_keyframes(model.trained.inference, label, seed, 20, spec)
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
                   "lowest_vertex": round(lowest_vertex(glb, animation), 4), "measures": table,
                   # every swing of a foot faster than FOOT_SPEED times its walker's pace (a jump)
                   "foot_jumps": [{**s, "speed": round(s["speed"], 3), "pace": round(s["pace"], 3)}
                                  for s in swings(glb, animation) if s["speed"] > FOOT_SPEED * s["pace"]]}
            rows.append(row)
            worst = {k: table[k].get("worst") for k in BOUNDS}
            print(f"  {label} seed {seed}: {row['characters']} characters, worst {worst}", file=sys.stderr)
    return rows, values


def draw(glb: Glb, moments: list[float], path: str) -> None:
    """The skinned bodies (and the furniture and items) at a few times, from the file alone."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from tests.gltf_tools import z_up

    times, values = glb.sample(glb.animation())
    fig = plt.figure(figsize=(5 * len(moments), 5))
    for n, moment in enumerate(moments):
        f = int(np.argmin(np.abs(times - moment)))
        ax = fig.add_subplot(1, len(moments), n + 1, projection="3d")
        # around the characters (the room is larger than what they do); the floor is the plot's bottom pane
        bodies = np.concatenate([glb.skinned_vertices(c, [f])[0] for c in glb.characters()])
        (x0, y0), (x1, y1) = bodies[:, :2].min(axis=0) - 0.5, bodies[:, :2].max(axis=0) + 0.5
        side = max(x1 - x0, y1 - y0, 2.0)
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        x0, x1, y0, y1 = cx - side / 2, cx + side / 2, cy - side / 2, cy + side / 2
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_zlim(0, side)
        ax.set_box_aspect((1, 1, 1))
        cache: dict = {}
        for i, node in enumerate(glb.json["nodes"]):
            if "mesh" not in node or node.get("name") in ("floor", "walls"):
                continue
            for primitive in glb.json["meshes"][node["mesh"]]["primitives"]:
                if "skin" not in node:  # only what stands near the characters
                    m = glb.world_matrices(i, values, len(times), cache)[f]
                    near = z_up(m[:3, 3][None])[0]
                    if not (x0 - 0.3 < near[0] < x1 + 0.3 and y0 - 0.3 < near[1] < y1 + 0.3):
                        continue
                triangles = glb.accessor(primitive["indices"]).astype(int).reshape(-1, 3)
                if "skin" in node:
                    character = glb.json["skins"][node["skin"]]["name"]
                    points, colour = glb.skinned_vertices(character, [f])[0], "tab:blue"
                else:
                    m = glb.world_matrices(i, values, len(times), cache)[f]
                    local = glb.accessor(primitive["attributes"]["POSITION"]).astype(float)
                    points = z_up(local @ m[:3, :3].T + m[:3, 3])
                    colour = "tab:red" if node.get("extras", {}).get("kind") == "object" and \
                        np.ptp(points[:, 2]) < 0.35 else "tan"
                ax.add_collection3d(Poly3DCollection(points[triangles], facecolor=colour, edgecolor="k",
                                                     linewidths=0.05, alpha=0.95 if colour == "tab:blue" else 0.6))
        ax.view_init(elev=22, azim=-65)
        ax.set_xticklabels([])
        ax.set_yticklabels([])
        ax.set_zticklabels([])
        ax.set_title(f"t = {times[f]:.1f} s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def make_run(picture: str | None = None) -> dict:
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
        if picture:
            duration = float(animation.times[-1])
            draw(glb, [0.3 * duration, 0.55 * duration, 0.8 * duration], picture)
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
    parser.add_argument("--picture", help="draw three moments of make run's snippet from its .glb into this PNG")
    args = parser.parse_args()
    started = time.perf_counter()
    load = os.getloadavg()
    rows, values = generated(args.labels, args.seeds, args.iterations)
    total = summary(values)
    run = make_run(args.picture)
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
