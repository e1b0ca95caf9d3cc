"""Benchmark: how long the shipped generators took to train and how fast they sample.

For each shipped model (``generator/models/*.pt``): the training time, epochs and best validation NLL that
the checkpoint records, and the wall time of sampling sequences of exactly 20 keyframes (f_termin replaced by
"never stop", so every sample runs all 20 transitions), over every label and several seeds, in one process
with torch's default threads. Run with ``make bench-generator``; the figures go to
``benchmarks/results/generator.json``. Not part of the test suite.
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

import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from generator.checkpoint import load_model  # noqa: E402
from generator.sampling import Sampler  # noqa: E402
from snippet.resources import shipped_models  # noqa: E402


class _NoStop:
    """Wraps a model so f_termin never stops: every sample has exactly ``max_keyframes`` keyframes."""

    def __init__(self, model):
        self.model = model

    def __getattr__(self, name):
        return getattr(self.model, name)

    def stop_logit(self, s):
        return torch.full(s.shape[:-1], -1e4)


def sample_times(model, label: str, seeds: int, keyframes: int = 20,
                 restrict: bool = True) -> list[tuple[float, float]]:
    """(wall, CPU) seconds of each sample; ``restrict=False``: the model alone (no sampling rule)."""
    times = []
    for seed in range(seeds):
        sampler = Sampler(model.model, label, seed, restrict=restrict)
        sampler.model = _NoStop(model.model)
        started, cpu = time.perf_counter(), time.process_time()
        result = sampler.sample(keyframes)
        times.append((time.perf_counter() - started, time.process_time() - cpu))
        assert len(result.keyframes) == keyframes
    return times


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="samples per label (default 10)")
    parser.add_argument("--out", default=str(ROOT / "benchmarks/results/generator.json"))
    args = parser.parse_args(argv)
    rows = []
    for path in shipped_models():
        model = load_model(path)
        info = model.info
        times, alone = [], []
        for label in model.labels:
            sample_times(model, label, 1)  # warm-up
            times += sample_times(model, label, args.seeds)
            alone += sample_times(model, label, args.seeds, restrict=False)
        cpu = [c for _, c in times]
        times = [w for w, _ in times]
        row = {"model": path.name, "labels": list(model.labels), "parameters": sum(p.numel() for p in
                                                                                   model.model.parameters()),
               "file_bytes": path.stat().st_size, "training_seconds": round(info.get("seconds", 0.0), 1),
               "epochs": info.get("epochs_done"), "best_epoch": info.get("best_epoch"),
               "best_validation_nll": info.get("best_validation_nll"), "stop_reason": info.get("stop_reason"),
               "sample_20_keyframes_median_s": round(statistics.median(times), 4),
               "sample_20_keyframes_max_s": round(max(times), 4), "samples": len(times),
               "sample_20_keyframes_cpu_median_s": round(statistics.median(cpu), 4),
               "sample_20_keyframes_cpu_max_s": round(max(cpu), 4),
               "alone_sample_20_keyframes_cpu_median_s": round(statistics.median(c for _, c in alone), 4),
               "alone_sample_20_keyframes_median_s": round(statistics.median(w for w, _ in alone), 4)}
        rows.append(row)
        print(f"{path.name}: trained {row['training_seconds']:.0f} s ({row['epochs']} epochs, best "
              f"{row['best_validation_nll']:.3f} nats/transition at epoch {row['best_epoch']}); "
              f"20 keyframes: median {row['sample_20_keyframes_median_s'] * 1000:.0f} ms, "
              f"max {row['sample_20_keyframes_max_s'] * 1000:.0f} ms over {len(times)} samples (CPU median "
              f"{row['sample_20_keyframes_cpu_median_s'] * 1000:.0f} ms; alone "
              f"{row['alone_sample_20_keyframes_cpu_median_s'] * 1000:.0f} ms)")
    out = {"command": "make bench-generator", "machine": platform.machine(), "python": platform.python_version(),
           "torch": torch.__version__, "threads": torch.get_num_threads(), "load_average": os.getloadavg(),
           "models": rows}
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
