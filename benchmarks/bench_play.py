"""Benchmark: interactive sessions (section 7.3) played by the scripted player.

For each label: ``--sessions`` sessions (seeds 0, 1, ...), each ``--steps`` actions of
:class:`app.interactive.scripted.ScriptedPlayer` after the first keyframe (so ``steps + 1`` keyframes; the paper's
interaction has 21). Recorded: the wall time of every :meth:`Session.step` (generation + instantiation of one
keyframe; the issue asks for at most 0.5 s), the constraints met, and the mean normalised GED of the
sessions' keyframe sequences to the closest training sequence of the label
(:func:`generator.metrics.mean_closest_distance`: Σ_k GED / Σ_k (|V| + |E| of both), in [0, 1]; the paper
reports 0.48), with novelty (no session identical to a training sequence). The training sequences are the
train split of the data file the model's checkpoint names. Run with ``make bench-play``; the figures go
to ``benchmarks/results/play.json``. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from app.interactive.scripted import ScriptedPlayer  # noqa: E402
from app.interactive.session import Session  # noqa: E402
from dsl.spec import load_spec  # noqa: E402
from generator.checkpoint import default_model_for  # noqa: E402
from generator.dataset import read_dataset  # noqa: E402
from generator.metrics import EditDistance, mean_closest_distance, novelty  # noqa: E402
from snippet.resources import shipped_spec  # noqa: E402


def quantile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


def bench_label(label: str, sessions: int, steps: int) -> dict:
    trained = default_model_for(label)
    venue = trained.vocabulary.venue_of(label)
    spec = load_spec(shipped_spec(venue))
    data = ROOT / trained.info["data"]
    training = [list(s.snippet.keyframes) for s in read_dataset(data)
                if s.split == "train" and s.snippet.label == label]
    step_seconds, starts, satisfied, total, sequences = [], [], 0, 0, []
    for seed in range(sessions):
        t0 = time.perf_counter()
        session = Session(trained, spec, label, seed=seed)
        starts.append(time.perf_counter() - t0)
        for step in ScriptedPlayer(session, seed).play(steps):
            step_seconds.append(step.seconds["total"])
            satisfied += step.satisfied
            total += step.total
        sequences.append(list(session.keyframes))
        print(f"  {label!r} session {seed + 1}/{sessions}: {len(session.keyframes)} keyframes, "
              f"median step {statistics.median(step_seconds[-steps:]):.3f} s", file=sys.stderr)
    distance = mean_closest_distance(sequences, training, EditDistance())
    return {
        "label": label, "venue": venue, "model": trained.name, "training_data": trained.info["data"],
        "training_sequences": len(training), "sessions": sessions, "keyframes_per_session": steps + 1,
        "step_seconds": {"median": round(statistics.median(step_seconds), 4),
                         "p95": round(quantile(step_seconds, 0.95), 4), "max": round(max(step_seconds), 4),
                         "over_0.5": sum(s > 0.5 for s in step_seconds), "steps": len(step_seconds)},
        "start_seconds": {"median": round(statistics.median(starts), 4), "max": round(max(starts), 4)},
        "constraints_met": round(satisfied / max(total, 1), 4),
        "mean_ged_to_closest_training": round(distance.mean, 4),
        "ged_per_session": [round(d, 4) for d in distance.distances],
        "compared_with_other_length": distance.other_length,
        "novelty": novelty(sequences, training),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--labels", nargs="+", default=["cook onion soup"])
    parser.add_argument("--sessions", type=int, default=20)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "play.json"))
    args = parser.parse_args(argv)
    results = [bench_label(label, args.sessions, args.steps) for label in args.labels]
    report = {"benchmark": "play", "python": platform.python_version(), "machine": platform.machine(),
              "cpus": os.cpu_count(), "results": results}
    Path(args.out).write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    for r in results:
        s = r["step_seconds"]
        print(f"{r['label']!r} ({r['venue']}, model {r['model']}): {r['sessions']} sessions x "
              f"{r['keyframes_per_session']} keyframes; step median {s['median']:.3f} s, p95 {s['p95']:.3f}, "
              f"max {s['max']:.3f} ({s['over_0.5']} of {s['steps']} over 0.5 s); constraints met "
              f"{r['constraints_met']:.1%}; mean GED to the closest training sequence "
              f"{r['mean_ged_to_closest_training']:.3f}; novel {r['novelty']:.0%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
