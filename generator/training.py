"""Training the generator (section 5.4, 5.5): teacher-forced NLL over random transition orders.

Every epoch draws a fresh random decision order for every transition (so the model learns the orders are
free), in batches of whole sequences; the loss is the mean NLL per transition. After each epoch the
validation NLL per transition is measured with one fixed set of orders, the weights with the lowest one are
kept, and training stops early after ``patience`` epochs without improvement. Randomness comes only from the
seed: the order of sequences and the decision orders of epoch e are drawn from ``(seed, e)``, so a resumed
run continues exactly as an uninterrupted one would. Budgets are epochs, never wall time.
"""

from __future__ import annotations

import copy
import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from generator.checkpoint import file_sha256, model_from, read_checkpoint, save_checkpoint
from generator.dataset import read_dataset
from generator.encoding import encode, transition_nll
from generator.errors import CheckpointError, DatasetError, TrainingError
from generator.model import GraphGenerator, ModelConfig
from generator.rules import rules_for
from generator.vocabulary import GeneratorVocabulary
from snippet.errors import UserError
from snippet.progress import ProgressBar

VALIDATION_ORDERS = 1_000_003  # the rng stream of the validation orders, apart from every epoch's


@dataclass(frozen=True)
class TrainingOptions:
    epochs: int = 30
    batch: int = 8  # sequences per step
    learning_rate: float = 2e-3
    patience: int = 4  # epochs without a better validation NLL before stopping
    seed: int = 0
    hidden: int = 64
    rounds: int = 3
    temporal: bool = True
    residual: bool = True  # ModelConfig.residual
    clip: float = 5.0  # gradient norm
    rules: bool = True  # train under the venue specs' rules (generator.rules), where a venue has a shipped spec


def _pairs(sequences):
    return [(s.snippet.keyframes, s.snippet.label) for s in sequences]


def evaluate_nll(model: GraphGenerator, pairs, seed, device="cpu", batch: int = 16) -> float:
    """Mean NLL per transition over ``pairs`` with orders drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    total, count = 0.0, 0
    model.eval()
    with torch.no_grad():
        for start in range(0, len(pairs), batch):
            encoded = encode(model.vocabulary, pairs[start:start + batch], rng, rules=model.rules).to(device)
            total += float(transition_nll(model, encoded).sum())
            count += encoded.n_transitions
    return total / max(count, 1)


def train(data: str | Path, out: str | Path, options: TrainingOptions = TrainingOptions(), *, resume: bool = False,
          device: str = "cpu", command: list[str] | None = None, progress: bool = True, stream=None) -> dict:
    """Train on ``data``'s train split, validate on its validation split, write ``out``; returns the record."""
    stream = stream or sys.stderr
    device = torch_device(device)
    sequences = read_dataset(data)
    train_set = [s for s in sequences if s.split == "train"]
    validation = [s for s in sequences if s.split == "validation"]
    if not train_set:
        raise DatasetError(f"{data}: no sequences in the train split")
    if not validation:
        raise DatasetError(f"{data}: no sequences in the validation split (early stopping needs one)")
    data_hash = file_sha256(data)
    vocabulary = GeneratorVocabulary.from_sequences(sequences)
    torch.manual_seed(options.seed)
    config = ModelConfig(options.hidden, options.rounds, options.temporal, options.residual)
    model = GraphGenerator(vocabulary, config, rules_for(sequences, vocabulary) if options.rules else None)
    optimizer = torch.optim.Adam(model.parameters(), lr=options.learning_rate)
    record = {"command": list(command or []), "data": str(data), "data_sha256": data_hash,
              "options": asdict(options), "epochs_done": 0, "best_epoch": 0, "best_validation_nll": None,
              "history": [], "finished": False, "seconds": 0.0, "train_sequences": len(train_set),
              "validation_sequences": len(validation)}
    best = copy.deepcopy(model.state_dict())
    bad_epochs = 0
    out = Path(out)
    if resume:
        record, best, bad_epochs = _resume(out, data_hash, model, optimizer, options)
    model.to(device)
    _optimizer_to(optimizer, device)
    train_pairs, validation_pairs = _pairs(train_set), _pairs(validation)
    started = time.perf_counter() - record["seconds"]
    run_started, first_epoch = time.perf_counter(), record["epochs_done"] + 1
    for epoch in range(first_epoch, options.epochs + 1):
        rng = np.random.default_rng([options.seed, epoch])
        order = rng.permutation(len(train_pairs))
        n_batches = math.ceil(len(order) / options.batch)
        bar = ProgressBar(n_batches, f"epoch {epoch}/{options.epochs}", stream=stream) if progress else None
        model.train()
        total, count = 0.0, 0
        for b in range(n_batches):
            chunk = [train_pairs[i] for i in order[b * options.batch:(b + 1) * options.batch]]
            encoded = encode(vocabulary, chunk, rng, rules=model.rules).to(device)
            nll = transition_nll(model, encoded)
            loss = nll.sum() / encoded.n_transitions
            if not bool(torch.isfinite(loss)):  # nothing is written: the checkpoint keeps its last finite epoch
                _diverged(f"the training loss is {float(loss.detach())} at epoch {epoch}, batch {b + 1}", options)
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), options.clip)
            optimizer.step()
            total += float(nll.detach().sum())
            count += encoded.n_transitions
            if bar is not None:
                left = eta(time.perf_counter() - run_started, epoch - first_epoch, b + 1, n_batches,
                           options.epochs - first_epoch + 1)
                bar.update(b + 1, f"train NLL {total / count:.3f}/transition, {left}")
        if bar is not None:
            bar.close()
        if not all(bool(torch.isfinite(p).all()) for p in model.parameters()):
            _diverged(f"the weights went non-finite in epoch {epoch}", options)
        validation_nll = evaluate_nll(model, validation_pairs, [options.seed, VALIDATION_ORDERS], device)
        if not math.isfinite(validation_nll):
            _diverged(f"the validation NLL is {validation_nll} after epoch {epoch}", options)
        improved = record["best_validation_nll"] is None or validation_nll < record["best_validation_nll"] - 1e-4
        if improved:
            best = copy.deepcopy({k: v.detach().cpu() for k, v in model.state_dict().items()})
            record["best_validation_nll"], record["best_epoch"] = validation_nll, epoch
            bad_epochs = 0
        else:
            bad_epochs += 1
        record["history"].append({"epoch": epoch, "train_nll": total / max(count, 1),
                                  "validation_nll": validation_nll})
        record["epochs_done"] = epoch
        record["seconds"] = time.perf_counter() - started
        if progress:
            print(f"epoch {epoch}: train {total / max(count, 1):.3f}, validation {validation_nll:.3f} nats/transition"
                  f"{' (best)' if improved else ''}", file=stream, flush=True)
        stop = bad_epochs >= options.patience or epoch == options.epochs
        record["finished"] = stop
        record["stop_reason"] = ("early stopping" if bad_epochs >= options.patience else "epochs") if stop else None
        _write(out, model, best, optimizer, record, bad_epochs, final=stop)
        if stop:
            break
    else:  # nothing left to do (a resume with no epochs left)
        record["finished"] = True
        record["stop_reason"] = record.get("stop_reason") or "epochs"
        _write(out, model, best, optimizer, record, bad_epochs, final=True)
    return record


def eta(elapsed: float, epochs_done: int, batches_done: int, batches: int, epochs: int) -> str:
    """``ETA 2:05`` for the epoch budget (early stopping may end sooner), from the rate of this run so far.

    >>> eta(30.0, 1, 5, 10, 4)  # 15 of 40 batches in 30 s: 25 more take 50 s
    'ETA 0:50'
    """
    done = epochs_done * batches + batches_done
    left = (epochs * batches - done) * elapsed / max(done, 1)
    minutes, seconds = divmod(int(round(left)), 60)
    return f"ETA {minutes}:{seconds:02d}"


def _diverged(what: str, options: TrainingOptions):
    raise TrainingError(f"training stopped: {what} (learning rate {options.learning_rate:g}); no checkpoint was "
                        "written for it: train again with a smaller learning rate")


def _write(out, model, best, optimizer, record, bad_epochs, final):
    shipped = GraphGenerator(model.vocabulary, model.config, model.rules)
    shipped.load_state_dict(best)
    resume = None
    if not final:
        resume = {"state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
                  "optimizer": _cpu(optimizer.state_dict()), "bad_epochs": bad_epochs}
    save_checkpoint(out, shipped, record, resume)


def _resume(out: Path, data_hash: str, model, optimizer, options: TrainingOptions):
    data = read_checkpoint(out)
    record = data["training"]
    if record.get("data_sha256") != data_hash:
        raise CheckpointError(f"{out}: this checkpoint was trained on other data (SHA-256 "
                              f"{str(record.get('data_sha256'))[:12]}…); resume with the same dataset")
    saved = {k: v for k, v in record.get("options", {}).items() if k != "epochs"}
    wanted = {k: v for k, v in asdict(options).items() if k != "epochs"}
    if saved != wanted:
        diff = ", ".join(f"{k}: {saved.get(k)!r} → {wanted.get(k)!r}" for k in wanted if saved.get(k) != wanted[k])
        raise CheckpointError(f"{out}: resuming needs the same options as the run that wrote it ({diff})")
    if "resume" not in data:
        raise CheckpointError(f"{out}: training finished ({record.get('stop_reason')}, epoch "
                              f"{record.get('epochs_done')}); there is nothing to resume")
    current = model_from(data, out, "state_dict")  # checks the weights fit
    del current
    model.load_state_dict(data["resume"]["state_dict"])
    optimizer.load_state_dict(data["resume"]["optimizer"])
    record["options"] = asdict(options)
    return record, data["state_dict"], int(data["resume"]["bad_epochs"])


def _cpu(value):
    if isinstance(value, torch.Tensor):
        return value.detach().cpu()
    if isinstance(value, dict):
        return {k: _cpu(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_cpu(v) for v in value]
    return value


def _optimizer_to(optimizer, device):
    for state in optimizer.state.values():
        for k, v in state.items():
            if isinstance(v, torch.Tensor) and k != "step":
                state[k] = v.to(device)


def torch_device(name: str) -> torch.device:
    """The torch device ``name`` names, where training can run; anything else is a :class:`UserError`."""
    try:
        device = torch.device(name)
    except RuntimeError as error:
        raise UserError(str(error)) from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise UserError(f"no CUDA device is available here (this torch build: {torch.__version__})")
    if device.type not in ("cpu", "cuda"):
        raise UserError("only cpu and cuda are supported")
    return device
