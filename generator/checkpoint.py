"""Generator checkpoints: one ``torch.save`` file of plain data.

Sampling (``snippet run``, ``generate``, ``play``, ``batch``: :func:`load_model`) reads it without torch, with the
restricted reader of :mod:`generator.weights` (as strict as ``torch.load(..., weights_only=True)``), into the numpy
model of :mod:`generator.inference`; training and ``--resume`` read it with ``torch.load(..., weights_only=True)``
(:func:`read_checkpoint`). Both make the same checks and say the same things of a bad file.

Contents: ``format``/``version``; the model's ``config``, ``vocabulary`` and spec ``rules`` (plain lists);
``state_dict``, the weights with the best validation loss; ``training`` — the command, the data file and its
SHA-256, epochs, the loss history, the seed; and, while training is unfinished, ``resume`` — the current weights, the
optimiser's state and the early-stopping counters, so ``snippet train --resume`` picks up where it stopped.
A finished checkpoint drops ``resume``: what ships is the best weights and how they were made.

Writes are atomic (a temporary file beside the target, then a rename). Anything else — a truncated file, a
file that is not a checkpoint, a checkpoint of another format version or whose weights do not fit the model
it describes — raises :class:`~generator.errors.CheckpointError` with one clear message.
"""

from __future__ import annotations

import hashlib
import io
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from generator.config import MAX_VOCABULARY, ModelConfig
from generator.errors import CheckpointError, GenerationError
from generator.header import check_model_file, shipped_model_for, unknown_activity
from generator.inference import InferenceModel
from generator.rules import SpecRules
from generator.sampling import generate
from generator.vocabulary import GeneratorVocabulary
from generator.weights import REFUSED, read_weights
from snippet.io import atomic_write_bytes
from snippet.model import KeyframeDescription
from snippet.resources import models_folder, shipped_models

if TYPE_CHECKING:
    from generator.model import GraphGenerator

FORMAT = "activity-snippets/generator"
VERSION = 1


def file_sha256(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def save_checkpoint(path: str | Path, model: GraphGenerator, training: dict, resume: dict | None = None) -> None:
    """Write a checkpoint atomically; ``model`` holds the weights to ship (the best so far)."""
    import torch  # training's

    path = Path(path)
    data = {"format": FORMAT, "version": VERSION, "config": model.config.to_dict(),
            "vocabulary": model.vocabulary.to_dict(),
            "rules": {venue: rules.to_dict() for venue, rules in sorted(model.rules.items())},
            "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
            "training": training}
    if resume is not None:
        data["resume"] = resume
    buffer = io.BytesIO()
    torch.save(data, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def read_checkpoint(path: str | Path) -> dict:
    """Load and check a checkpoint file's plain data with torch (``weights_only=True``; no model built): what
    training and ``--resume`` read, optimiser state included. Sampling reads with :func:`read_weights` instead."""
    import torch  # training's: sampling reads checkpoints without it (load_model)

    path = Path(path)
    check_model_file(path)
    try:
        with warnings.catch_warnings():  # torch's remarks on foreign pickles: the message below says it all
            warnings.simplefilter("ignore")
            data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # noqa: BLE001 - a foreign file fails torch.load in any way (KeyError for plain text)
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        with open(path, "rb") as f:
            zipped = f.read(4) == b"PK\x03\x04"  # torch.save's container: a zip file that does not open is cut short
        if "Weights only load failed" in first:
            raise CheckpointError(f"{path}: {REFUSED}") from None
        truncated = zipped or isinstance(error, EOFError)
        what = "a truncated or damaged checkpoint" if truncated else "not a generator checkpoint"
        raise CheckpointError(f"{path}: {what} ({first[:160]})") from None
    return _checked(data, path)


def read_weights_checkpoint(path: str | Path) -> dict:
    """:func:`read_checkpoint` without torch: the same checks, the same errors, every tensor a numpy array
    (:mod:`generator.weights`'s restricted reader)."""
    path = Path(path)
    check_model_file(path)
    return _checked(read_weights(path), path)


def _checked(data, path: Path) -> dict:
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        found = data.get("format") if isinstance(data, dict) else None
        detail = f"its format is {found!r}" if isinstance(found, str) else "it has no generator format tag"
        raise CheckpointError(f"{path}: not a generator checkpoint ({detail}; expected {FORMAT!r})")
    if data.get("version") != VERSION:
        raise CheckpointError(f"{path}: checkpoint version {data.get('version')!r} is not supported (this is "
                              f"version {VERSION}); retrain it with `snippet train`")
    for key in ("config", "vocabulary", "state_dict", "training"):
        if not isinstance(data.get(key), dict):
            raise CheckpointError(f"{path}: not a complete generator checkpoint (no {key!r})")
    return data


def _description(data: dict, path: str | Path) -> tuple[ModelConfig, GeneratorVocabulary, dict[str, SpecRules]]:
    """The checkpoint's config, vocabulary and spec rules, bounded before any weight is used."""
    try:
        config = ModelConfig.from_dict(data["config"])
        vocabulary = GeneratorVocabulary.from_dict(data["vocabulary"])
        for name in ("node_categories", "interactions", "statuses", "labels"):
            if len(getattr(vocabulary, name)) > MAX_VOCABULARY:
                raise ValueError(f"{len(getattr(vocabulary, name))} {name.replace('_', ' ')}, at most "
                                 f"{MAX_VOCABULARY}")
    except (KeyError, TypeError, ValueError, AttributeError) as error:
        raise CheckpointError(f"{path}: the checkpoint's model description is unreadable ({str(error)[:200]})") \
            from None
    try:
        rules = {str(venue): SpecRules.from_dict(value) for venue, value in (data.get("rules") or {}).items()}
    except (KeyError, TypeError, ValueError, AttributeError) as error:
        raise CheckpointError(f"{path}: the checkpoint's spec rules are unreadable ({str(error)[:200]})") from None
    return config, vocabulary, rules


def _diverged(path: str | Path, name: str) -> CheckpointError:
    return CheckpointError(f"{path}: the weight {name!r} holds NaN or infinite values (a training that diverged); "
                           "retrain it with `snippet train`, a smaller --lr")


def _unfit(path: str | Path, why: str) -> CheckpointError:
    return CheckpointError(f"{path}: the weights do not fit this version's model ({why[:200]}); retrain it with "
                           "`snippet train`")


def model_from(data: dict, path: str | Path, state: str = "state_dict") -> GraphGenerator:
    """The torch model of :func:`read_checkpoint`'s ``data`` (``state``: the shipped weights or, for ``--resume``,
    the current ones)."""
    import torch

    from generator.model import GraphGenerator

    config, vocabulary, rules = _description(data, path)
    model = GraphGenerator(vocabulary, config, rules)
    try:
        weights = data[state] if state == "state_dict" else data["resume"][state]
        bad = next((name for name, value in weights.items()
                    if isinstance(value, torch.Tensor) and value.is_floating_point()
                    and not bool(torch.isfinite(value).all())), None)
        if bad is not None:
            raise _diverged(path, bad)
        model.load_state_dict(weights)
    except (RuntimeError, KeyError, AttributeError) as error:
        raise _unfit(path, str(error).strip().splitlines()[0]) from None
    return model.eval()


def inference_from(data: dict, path: str | Path) -> InferenceModel:
    """The numpy model (:mod:`generator.inference`) of :func:`read_weights_checkpoint`'s ``data``: the same
    checks as :func:`model_from`, no torch."""
    config, vocabulary, rules = _description(data, path)
    weights = data["state_dict"]
    bad = next((name for name, value in weights.items() if isinstance(value, np.ndarray)
                and value.dtype.kind == "f" and not bool(np.isfinite(value).all())), None)
    if bad is not None:
        raise _diverged(path, bad)
    try:
        return InferenceModel(vocabulary, config, rules, weights)
    except ValueError as error:
        raise _unfit(path, str(error)) from None


def torch_model_of(model: InferenceModel) -> GraphGenerator:
    """The torch model with ``model``'s weights (teacher forcing's likelihood; training)."""
    import torch

    from generator.model import GraphGenerator

    torch_model = GraphGenerator(model.vocabulary, model.config, model.rules)
    torch_model.load_state_dict({name: torch.from_numpy(value.copy()) for name, value in model.weights.items()})
    return torch_model.eval()


class TrainedGenerator:
    """A loaded generator behind the evaluation protocol: ``labels``, ``transition_nll``, ``sample``.

    ``model``: the numpy model a checkpoint loads as (:mod:`generator.inference`), or a torch
    :class:`~generator.model.GraphGenerator`. Sampling uses the numpy one (:attr:`inference`), never importing
    torch; the likelihood uses the torch one (:attr:`model`, made from the same weights the first time it is asked
    for)."""

    def __init__(self, model: InferenceModel | GraphGenerator, path: str | Path | None = None, info: dict | None = None,
                 restrict: bool = True):
        self._given = model
        self._torch = None if isinstance(model, InferenceModel) else model
        self.path = None if path is None else Path(path)
        self.info = info or {}
        self.restrict = restrict  # False: samples of the model alone, no sampling rule (generator.sampling)

    @property
    def inference(self) -> InferenceModel:
        """The model to sample from: numpy (a torch model's weights as they are now)."""
        return InferenceModel.of(self._given)

    @property
    def model(self) -> GraphGenerator:
        """The torch model (imports torch): teacher forcing, saving, training."""
        if self._torch is None:
            self._torch = torch_model_of(self._given)
        return self._torch

    def alone(self) -> TrainedGenerator:
        """The same model sampled without the sampler's rules (what it learnt, and its spec's rules, only)."""
        alone = TrainedGenerator(self._given, self.path, self.info, restrict=False)
        alone._torch = self._torch
        return alone

    @property
    def labels(self) -> tuple[str, ...]:
        return self._given.vocabulary.labels

    @property
    def vocabulary(self) -> GeneratorVocabulary:
        return self._given.vocabulary

    @property
    def name(self) -> str:
        return self.path.stem if self.path else "generator"

    def _check(self, keyframes: Sequence[KeyframeDescription], label: str) -> None:
        vocabulary = self.vocabulary
        if label not in vocabulary.label_index:
            raise GenerationError(f"unknown activity label {label!r}; this model knows: {', '.join(self.labels)}")
        for k, frame in enumerate(keyframes):
            for node in frame.nodes:
                if node.category not in vocabulary.node_index:
                    raise GenerationError(f"keyframe {k + 1}: node category {node.category!r} is unknown to "
                                          f"this model")
            for edge in frame.edges:
                for c in edge.categories:
                    if c not in (vocabulary.statuses if edge.is_self else vocabulary.interactions):
                        raise GenerationError(f"keyframe {k + 1}: edge category {c!r} is unknown to this model")

    def transition_nll(self, keyframes: Sequence[KeyframeDescription], label: str, rng=None) -> list[float]:
        """NLL (nats) of each transition G_k → G_{k+1} (G_0 empty) for one random order drawn from ``rng``."""
        return self.batch_transition_nll([(keyframes, label)], rng)[0]

    def batch_transition_nll(self, sequences: Sequence[tuple[Sequence[KeyframeDescription], str]], rng=None,
                             batch: int = 16) -> list[list[float]]:
        import torch

        from generator.encoding import encode, transition_nll

        rng = np.random.default_rng(rng)
        out: list[list[float]] = []
        for keyframes, label in sequences:
            self._check(keyframes, label)
        with torch.no_grad():
            for start in range(0, len(sequences), batch):
                chunk = sequences[start:start + batch]
                encoded = encode(self.vocabulary, chunk, rng, rules=self.model.rules)
                nll = transition_nll(self.model, encoded).tolist()
                offset = 0
                for keyframes, _ in chunk:
                    out.append(nll[offset:offset + len(keyframes)])
                    offset += len(keyframes)
        return out

    def sample(self, label: str, rng=None, temperature: float = 1.0, max_keyframes: int = 20,
               init: KeyframeDescription | None = None) -> list[KeyframeDescription]:
        return generate(self.inference, label, rng=rng, temperature=temperature, max_keyframes=max_keyframes,
                        init=init, restrict=self.restrict).keyframes


def load_model(path: str | Path) -> TrainedGenerator:
    """A checkpoint's best weights as a :class:`TrainedGenerator`, read without torch (:mod:`generator.weights`)."""
    data = read_weights_checkpoint(path)
    return TrainedGenerator(inference_from(data, path), path, data["training"])


def default_model_for(label: str) -> TrainedGenerator:
    """The shipped model that knows ``label``; an unknown label lists every shipped label.

    The labels are looked up in the files' headers first (:func:`generator.header.shipped_model_for`, no
    weights read), so only the model that knows the label is loaded."""
    path = shipped_model_for(label)
    if path is not None:
        return load_model(path)
    known: list[str] = []
    for path in shipped_models():
        model = load_model(path)
        if label in model.labels:
            return model
        known.extend(model.labels)
    if not known:
        raise GenerationError(f"no default models in {models_folder()}; run `make models` or give a checkpoint")
    raise unknown_activity(label, known)
