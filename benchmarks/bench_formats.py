"""Export times and file sizes of `make run`'s snippet (`make bench-formats`): the skeletons' postures, the .glb,
the 3D page, the BVH files and the USD stage (.usda and .usdc), each made from out/serve-food/snippet.json as
`snippet run` makes it. CPU seconds of this process (the median of --repeats), the machine's load average beside
them; results in benchmarks/results/formats.json.

    .venv/bin/python benchmarks/bench_formats.py [out/serve-food]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from app.animation import animate  # noqa: E402
from app.export import bvh, gltf, skeleton, usd, viewer  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "formats.json"


def measure(make, repeats: int):
    cpu = []
    for _ in range(repeats):
        start = time.process_time()
        out = make()
        cpu.append(time.process_time() - start)
    return out, round(statistics.median(cpu), 3)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", default="out/serve-food", help="a `snippet run` folder (snippet.json)")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    source = Path(args.folder) / "snippet.json"
    if not source.is_file():
        print(f"error: {source}: no such file (make run writes it)", file=sys.stderr)
        return 2
    snippet, spec = gltf.load_posed(str(source), None)
    animation = animate(snippet, spec)
    motions, posing = measure(lambda: skeleton.motions(snippet, spec, animation), args.repeats)
    rows = {"skeletons (postures of every character)": {"cpu_seconds": posing}}
    made = {
        "snippet.glb": lambda: gltf.export_glb(snippet, spec, animation),
        "snippet.html": lambda: viewer.render_html(snippet, spec, animation, motions=motions).encode("utf-8"),
        "<character>.bvh (all)": lambda: b"".join(bvh.bvh_files(motions).values()),
        "snippet.usda": lambda: usd.export_usd(snippet, spec, animation, motions=motions),
        "snippet.usdc": lambda: usd.export_usd(snippet, spec, animation, ".usdc", motions=motions),
    }
    for name, make in made.items():
        data, cpu = measure(make, args.repeats)
        rows[name] = {"cpu_seconds": cpu, "bytes": len(data)}
    result = {"snippet": str(source), "characters": len(motions), "instances": len(animation.tracks),
              "samples": len(animation.times), "seconds": round(float(animation.times[-1]), 2),
              "repeats": args.repeats, "load_average": [round(x, 2) for x in os.getloadavg()],
              "note": "the glb poses the skeletons itself; the page, BVH and USD rows start from the skeletons row",
              "rows": rows}
    RESULTS.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
