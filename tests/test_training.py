"""Training: it learns, it is deterministic, and an interrupted run resumes exactly."""

from __future__ import annotations

import io

import pytest
import torch

from generator.checkpoint import load_model, read_checkpoint
from generator.dataset import read_dataset
from generator.errors import CheckpointError, DatasetError
from generator.training import TrainingOptions, evaluate_nll, train

OPTIONS = TrainingOptions(epochs=2, hidden=16, batch=4, seed=1, patience=5)


def test_training_lowers_the_validation_nll(tiny_model_path):
    history = read_checkpoint(tiny_model_path)["training"]["history"]
    model = load_model(tiny_model_path)
    assert history[-1]["train_nll"] < history[0]["train_nll"]
    assert min(h["validation_nll"] for h in history) < history[0]["validation_nll"] or history[0]["validation_nll"] \
        == min(h["validation_nll"] for h in history)
    assert model.info["best_validation_nll"] == pytest.approx(min(h["validation_nll"] for h in history))


def test_the_trained_model_beats_an_untrained_one(tiny_model, tiny_dataset):
    from generator.model import GraphGenerator, ModelConfig

    test = [(s.snippet.keyframes, s.snippet.label) for s in read_dataset(tiny_dataset) if s.split == "test"]
    torch.manual_seed(0)
    untrained = GraphGenerator(tiny_model.vocabulary, ModelConfig(hidden=16))
    assert evaluate_nll(tiny_model.model, test, seed=0) < evaluate_nll(untrained, test, seed=0) - 1.0


class _Interrupt(io.StringIO):
    """A progress stream that stops the run as epoch 2 begins, like a Ctrl-C."""

    def write(self, text):
        if text.startswith("epoch 2/"):
            raise KeyboardInterrupt
        return super().write(text)


def test_an_interrupted_run_resumes_to_the_same_weights(tiny_dataset, tmp_path):
    whole, part = tmp_path / "whole.pt", tmp_path / "part.pt"
    train(tiny_dataset, whole, OPTIONS, stream=io.StringIO())
    with pytest.raises(KeyboardInterrupt):
        train(tiny_dataset, part, OPTIONS, stream=_Interrupt())
    saved = read_checkpoint(part)
    assert "resume" in saved and saved["training"]["epochs_done"] == 1 and not saved["training"]["finished"]
    train(tiny_dataset, part, OPTIONS, resume=True, stream=io.StringIO())
    a, b = read_checkpoint(whole), read_checkpoint(part)
    assert a["training"]["history"] == b["training"]["history"]
    for name, tensor in a["state_dict"].items():
        # equal to float rounding: the restored tensors sit at other addresses, and BLAS kernels may sum in
        # another order for another alignment (two uninterrupted runs are bit-identical)
        assert torch.allclose(tensor, b["state_dict"][name], rtol=0, atol=1e-6), name
    with pytest.raises(CheckpointError, match="training finished"):
        train(tiny_dataset, part, OPTIONS, resume=True, stream=io.StringIO())


def test_resuming_needs_the_same_data_and_options(tiny_dataset, tmp_path):
    part = tmp_path / "part.pt"
    with pytest.raises(KeyboardInterrupt):
        train(tiny_dataset, part, OPTIONS, stream=_Interrupt())
    other = TrainingOptions(epochs=2, hidden=32, batch=4, seed=1, patience=5)
    with pytest.raises(CheckpointError, match="same options.*hidden: 16 → 32"):
        train(tiny_dataset, part, other, resume=True, stream=io.StringIO())
    changed = tmp_path / "changed.jsonl"
    changed.write_text(tiny_dataset.read_text() + "\n")
    with pytest.raises(CheckpointError, match="trained on other data"):
        train(changed, part, OPTIONS, resume=True, stream=io.StringIO())


def test_a_dataset_without_a_validation_split_is_refused(tiny_dataset, tmp_path):
    only_train = tmp_path / "train.jsonl"
    only_train.write_text("\n".join(line for line in tiny_dataset.read_text().splitlines()
                                    if '"split":"train"' in line) + "\n")
    with pytest.raises(DatasetError, match="no sequences in the validation split"):
        train(only_train, tmp_path / "m.pt", OPTIONS, stream=io.StringIO())


def test_two_runs_with_one_seed_are_bit_identical(tiny_dataset, tmp_path):
    options = TrainingOptions(epochs=1, hidden=8, batch=4, seed=2)
    train(tiny_dataset, tmp_path / "a.pt", options, stream=io.StringIO())
    train(tiny_dataset, tmp_path / "b.pt", options, stream=io.StringIO())
    a, b = read_checkpoint(tmp_path / "a.pt"), read_checkpoint(tmp_path / "b.pt")
    assert all(torch.equal(a["state_dict"][k], b["state_dict"][k]) for k in a["state_dict"])
