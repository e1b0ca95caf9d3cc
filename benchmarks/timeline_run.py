"""A timeline of `snippet run`'s processes for make run's snippet: when each is busy with what, and when it waits.

The main job (``make_snippet("serve food", 0, parallel=True)``, what ``snippet run`` calls) runs here with the
drawing steps wrapped (the wrappers are in place before the run forks its processes, so the generator's and the
drawer's record too): each wrapped call's process, name, start and end (``time.perf_counter``, one clock for every
process of the machine) and CPU seconds, and each wait on a pipe (``Connection.recv``). Prints one table per process,
in time order from the run's start, nested calls indented, and the share of the run's wall time each process was
busy; ``--json`` writes the events. Measures; asserts nothing.

    PYTHONPATH=. .venv/bin/python benchmarks/timeline_run.py [--json benchmarks/results/timeline.json]
"""

from __future__ import annotations

import argparse
import functools
import json
import multiprocessing.connection
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

EVENTS = Path(tempfile.mkdtemp(prefix="snippet-timeline-"))
_DEPTH = {"n": 0}


def _record(name: str, start: float, end: float, cpu: float, depth: int) -> None:
    with open(EVENTS / f"{os.getpid()}.jsonl", "a") as out:
        out.write(json.dumps({"pid": os.getpid(), "name": name, "start": start, "end": end, "cpu": cpu,
                              "depth": depth}) + "\n")


def _wrap(owner, attribute: str, name: str) -> None:
    inner = getattr(owner, attribute)

    @functools.wraps(inner)
    def timed(*args, **kwargs):
        depth = _DEPTH["n"]
        _DEPTH["n"] += 1
        start, cpu = time.perf_counter(), time.process_time()
        try:
            return inner(*args, **kwargs)
        finally:
            _DEPTH["n"] -= 1
            _record(name, start, time.perf_counter(), time.process_time() - cpu, depth)

    setattr(owner, attribute, timed)


def instrument() -> None:
    import app.animation
    import app.check
    from app import make
    from app import run as end_to_end
    from app.export import frames, gltf, pictures, render, skeleton, viewer

    for owner, attribute, name in [
        (end_to_end, "instantiate_keyframes", "instantiate"), (end_to_end, "compile_constraints", "compile"),
        (app.animation, "animate", "animate"), (app.check, "check_snippet", "check"),
        (skeleton, "motions", "skeletons"), (viewer, "render_html", "html"), (gltf, "export_glb", "glb"),
        (pictures, "warm_up", "pictures: warm-up"),
        (pictures.KeyframePictures, "draw_descriptions", "pictures: descriptions"),
        (pictures.KeyframePictures, "images", "pictures: scenes"), (frames, "picture_files", "pictures: PNG files"),
        (render, "gif_canvas", "GIF: background"), (frames, "paint_frames", "GIF: paint frames"),
        (frames, "gif_bytes", "GIF: encode"), (frames, "gif_tail", "GIF: encode tail"),
        (make, "_generate", "generate"), (make, "load", "load inputs"),
        (multiprocessing.connection.Connection, "recv", "wait: recv"),
    ]:
        _wrap(owner, attribute, name)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the events here")
    parser.add_argument("--activity", default="serve food")
    args = parser.parse_args()
    instrument()
    from app.make import make_snippet

    started = time.perf_counter()
    made = make_snippet(args.activity, 0, parallel=True)
    ended = time.perf_counter()
    time.sleep(0.3)  # the forked processes' last records
    events = [json.loads(line) for path in sorted(EVENTS.glob("*.jsonl")) for line in path.read_text().splitlines()]
    main_pid = os.getpid()
    names = {main_pid: "main"}
    for event in events:
        if event["pid"] != main_pid and event["name"] in ("generate", "load inputs"):
            names[event["pid"]] = "generator"
    for event in events:
        names.setdefault(event["pid"], "drawer")
    wall = ended - started
    print(f"run: {wall:.2f} s wall; report timings {made.report['timings']}; load {os.getloadavg()}")
    for pid in sorted({e["pid"] for e in events}, key=lambda p: (names[p] != "main", names[p])):
        mine = sorted((e for e in events if e["pid"] == pid), key=lambda e: (e["start"], e["depth"]))
        busy = sum(e["end"] - e["start"] for e in mine if e["depth"] == 0 and not e["name"].startswith("wait"))
        print(f"\n{names[pid]} (pid {pid}): top-level steps {busy:.2f} s of the run's {wall:.2f} s")
        for e in mine:
            print(f"  {e['start'] - started:6.2f} -> {e['end'] - started:6.2f}  {e['end'] - e['start']:5.2f} s "
                  f"(cpu {e['cpu']:5.2f})  {'  ' * e['depth']}{e['name']}")
    if args.json:
        args.json.write_text(json.dumps({"wall": wall, "timings": made.report["timings"], "load": os.getloadavg(),
                                         "events": [{**e, "process": names[e["pid"]], "start": e["start"] - started,
                                                     "end": e["end"] - started} for e in events]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
