"""Benchmark: how long the shipped generators took to train and how fast they load and sample, without torch.

For each shipped model (``generator/models/*.pt``): the training time, epochs and best validation NLL that
the checkpoint records; the time to load it for sampling (:func:`generator.checkpoint.load_model`: the restricted
reader and the numpy model, no torch); and the wall and CPU time of sampling sequences of exactly 20 keyframes
with the numpy sampler (f_termin replaced by "never stop", so every sample runs all 20 transitions), over every
label and several seeds, restricted and alone. Start-up, each in a fresh interpreter: importing what samples
(``generator.checkpoint``, ``generator.sampling``) and, for comparison, importing torch — what sampling paid
before it ran on numpy; the record says whether torch was imported at all (it must not be). Run with
``make bench-generator``; the figures go to ``benchmarks/results/generator.json``. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from generator.checkpoint import load_model  # noqa: E402
from generator.sampling import Sampler  # noqa: E402
from snippet.resources import shipped_models  # noqa: E402


class _NoStop:
    """Wraps a numpy model so f_termin never stops: every sample has exactly ``max_keyframes`` keyframes."""

    def __init__(self, model):
        self.model = model

    def __getattr__(self, name):
        return getattr(self.model, name)

    def stop_logit(self, s):
        return np.full(s.shape[:-1], -1e4, dtype=np.float32)


def fresh_import_seconds(statement: str) -> tuple[float, float]:
    """(wall, CPU) seconds of ``statement`` in a fresh interpreter, the interpreter's own start-up left out."""
    code = ("import resource, sys, time; sys.path.insert(0, sys.argv[1]); t = time.perf_counter(); "
            "c = resource.getrusage(resource.RUSAGE_SELF); " + statement
            + "; d = resource.getrusage(resource.RUSAGE_SELF); "
            "print(time.perf_counter() - t, d.ru_utime + d.ru_stime - c.ru_utime - c.ru_stime)")
    done = subprocess.run([sys.executable, "-c", code, str(ROOT)], capture_output=True, text=True, check=True)
    wall, cpu = map(float, done.stdout.split())
    return wall, cpu


def sample_times(model, label: str, seeds: int, keyframes: int = 20,
                 restrict: bool = True) -> list[tuple[float, float]]:
    """(wall, CPU) seconds of each sample; ``restrict=False``: the model alone (no sampling rule)."""
    times = []
    for seed in range(seeds):
        sampler = Sampler(model.inference, label, seed, restrict=restrict)
        sampler.model = _NoStop(sampler.model)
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
        load_model(path)  # warm-up (the file in the page cache)
        started, cpu = time.perf_counter(), time.process_time()
        model = load_model(path)
        load_wall, load_cpu = time.perf_counter() - started, time.process_time() - cpu
        info = model.info
        times, alone = [], []
        for label in model.labels:
            sample_times(model, label, 1)  # warm-up
            times += sample_times(model, label, args.seeds)
            alone += sample_times(model, label, args.seeds, restrict=False)
        cpu = [c for _, c in times]
        times = [w for w, _ in times]
        row = {"model": path.name, "labels": list(model.labels),
               "parameters": sum(int(w.size) for w in model.inference.weights.values()),
               "file_bytes": path.stat().st_size, "load_s": round(load_wall, 4), "load_cpu_s": round(load_cpu, 4),
               "training_seconds": round(info.get("seconds", 0.0), 1),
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
              f"{row['alone_sample_20_keyframes_cpu_median_s'] * 1000:.0f} ms); loaded in {load_wall * 1000:.0f} ms")
    torch_imported = "torch" in sys.modules  # after loading and sampling every model: must be False
    sampling_import = fresh_import_seconds("import generator.checkpoint, generator.sampling")
    torch_import = fresh_import_seconds("import torch")
    print(f"imports: what samples {sampling_import[0]:.2f} s wall ({sampling_import[1]:.2f} s CPU); torch, no longer "
          f"imported to sample, {torch_import[0]:.2f} s wall ({torch_import[1]:.2f} s CPU); torch imported here: "
          f"{torch_imported}")
    out = {"command": "make bench-generator" + (f" (--seeds {args.seeds})" if args.seeds != 10 else ""),
           "machine": platform.machine(), "python": platform.python_version(), "numpy": np.__version__,
           "sampler": "numpy (generator.inference)",
           "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"), "torch_imported_to_sample": torch_imported,
           "import_sampling_s": round(sampling_import[0], 3), "import_sampling_cpu_s": round(sampling_import[1], 3),
           "import_torch_s_no_longer_paid": round(torch_import[0], 3),
           "import_torch_cpu_s_no_longer_paid": round(torch_import[1], 3), "torch": metadata.version("torch"),
           "load_average": os.getloadavg(), "models": rows}
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
