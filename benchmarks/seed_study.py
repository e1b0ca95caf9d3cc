"""Is the temporal module worth it? Test NLL and GED of several training seeds, with and without it (issue 16).

For one dataset: ``snippet train`` with seeds 0, 1, 2 (``--seeds``), once as the model and once as the
ablation without the temporal module (``--no-temporal``), each with the epochs of the shipped models
(``--epochs``, 8); then ``snippet eval``'s metrics of each checkpoint — the test split's NLL per transition
(one likelihood, whatever the sampling) and the GED of 20 sequences per label, sampled alone (no sampling
rule), to the closest training sequence — and their mean and spread (sample standard deviation) per variant.
Checkpoints are written to ``--models`` (not shipped; a checkpoint already there is reused), the figures to
``--out``. Run with ``make seeds`` (both datasets); CPU, one torch thread. Two variants can run side by side
(``--variants model`` and ``--variants "no temporal"``, each with its own ``--out``), then one run with
``--reuse`` of both logs writes the figures of all.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from generator.checkpoint import load_model  # noqa: E402
from generator.dataset import read_dataset  # noqa: E402
from generator.evaluate import evaluate, json_safe  # noqa: E402

VARIANTS = {"model": [], "no temporal": ["--no-temporal"]}


def train(data: str, out: Path, seed: int, epochs: int, extra: list[str]) -> float:
    """CPU seconds of one ``snippet train`` run (its own process, one torch thread)."""
    if out.exists():
        return float("nan")
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    before = os.times()
    subprocess.run([sys.executable, "-m", "app", "train", "--data", data, "--out", str(out), "--epochs", str(epochs),
                    "--seed", str(seed), "--quiet", *extra], check=True, env=env, cwd=ROOT)
    after = os.times()
    return (after.children_user - before.children_user) + (after.children_system - before.children_system)


def summary(values: list[float]) -> dict:
    return {"values": values, "mean": statistics.fmean(values),
            "sd": statistics.stdev(values) if len(values) > 1 else 0.0,
            "min": min(values), "max": max(values)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True)
    parser.add_argument("--name", required=True, help="kitchen or venues: names the checkpoints and the figures")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--epochs", type=int, default=8)
    parser.add_argument("--samples", type=int, default=20)
    parser.add_argument("--models", default=str(ROOT / "data/seeds"))
    parser.add_argument("--out", default=None)
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS),
                        help="train and evaluate only these (the figures then cover the checkpoints already there)")
    parser.add_argument("--reuse", nargs="+", default=[], metavar="LOG",
                        help="runs already measured: the JSON lines an earlier run printed (two variants run side by "
                             "side, each with --variants, then one run over both with --reuse of their logs); a "
                             "checkpoint with a run there is neither trained nor evaluated again")
    args = parser.parse_args(argv)
    measured = {}
    for log in args.reuse:
        for line in Path(log).read_text().splitlines():
            if line.startswith("{"):
                run = json.loads(line)
                measured[run["checkpoint"]] = run
    out = Path(args.out or ROOT / f"benchmarks/results/seeds-{args.name}.json")
    folder = Path(args.models)
    folder.mkdir(parents=True, exist_ok=True)
    sequences = read_dataset(args.data)
    runs = []
    for variant, extra in VARIANTS.items():
        for seed in args.seeds:
            path = folder / f"{args.name}-{variant.replace(' ', '-')}-seed{seed}.pt"
            if variant not in args.variants and not path.exists():
                continue
            if str(path) in measured:
                runs.append(measured[str(path)])
                continue
            cpu = train(args.data, path, seed, args.epochs, extra) if variant in args.variants else float("nan")
            model = load_model(path)
            started = time.process_time()
            report = evaluate({"alone": model.alone()}, sequences, samples=args.samples, seed=0, markov=False,
                              show_progress=False, reference=False)
            result = report["results"]["alone"]
            runs.append({"variant": variant, "seed": seed, "checkpoint": str(path),
                         "train_cpu_seconds": cpu, "train_seconds_recorded": model.info.get("seconds"),
                         "best_epoch": model.info.get("best_epoch"),
                         "validation_nll": model.info.get("best_validation_nll"),
                         "test_nll": result["nll_per_transition"], "ged": result["ged_to_closest_training"],
                         "valid_sequences": result["valid_sequences"], "valid_keyframes": result["valid_keyframes"],
                         "uncaused": result["causality_violations"], "eval_cpu_seconds": time.process_time() - started})
            print(json.dumps(json_safe(runs[-1])), flush=True)
    variants = {}
    for variant in VARIANTS:
        mine = [r for r in runs if r["variant"] == variant]
        if mine:
            variants[variant] = {key: summary([r[key] for r in mine]) for key in ("test_nll", "validation_nll", "ged")}
    by_seed = {(r["variant"], r["seed"]): r["test_nll"] for r in runs}
    gain = {seed: by_seed[("no temporal", seed)] - by_seed[("model", seed)] for seed in args.seeds
            if ("model", seed) in by_seed and ("no temporal", seed) in by_seed}
    record = {"data": args.data, "epochs": args.epochs, "seeds": args.seeds, "samples_per_label": args.samples,
              "load_average": os.getloadavg(), "runs": runs, "variants": variants,
              "test_nll_gain_of_the_lstm_per_seed": gain}
    out.write_text(json.dumps(json_safe(record), indent=2) + "\n")
    for variant, figures in variants.items():
        print(f"{variant}: test NLL {figures['test_nll']['mean']:.3f} ± {figures['test_nll']['sd']:.3f}, "
              f"GED {figures['ged']['mean']:.3f} ± {figures['ged']['sd']:.3f}")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
