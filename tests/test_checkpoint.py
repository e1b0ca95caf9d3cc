"""Checkpoints: a round trip keeps the model exactly; anything else is one clear CheckpointError."""

from __future__ import annotations

import json
import pickle

import pytest
import torch

from generator.checkpoint import FORMAT, load_model, read_checkpoint, save_checkpoint
from generator.errors import CheckpointError
from generator.sampling import generate


def test_round_trip_keeps_the_likelihood_and_the_samples(tiny_model, tmp_path):
    path = tmp_path / "copy.pt"
    save_checkpoint(path, tiny_model.model, dict(tiny_model.info))
    again = load_model(path)
    keyframes = generate(tiny_model.model, "serve food", rng=3).keyframes
    assert again.transition_nll(keyframes, "serve food", rng=1) == tiny_model.transition_nll(keyframes, "serve food",
                                                                                              rng=1)
    assert generate(again.model, "serve food", rng=3).keyframes == keyframes
    assert again.vocabulary == tiny_model.vocabulary


def test_the_checkpoint_records_how_it_was_made(tiny_model_path, tiny_dataset):
    data = read_checkpoint(tiny_model_path)
    training = data["training"]
    assert data["format"] == FORMAT and training["finished"] and "resume" not in data
    assert len(training["data_sha256"]) == 64 and training["data"] == str(tiny_dataset)
    assert [h["epoch"] for h in training["history"]] == list(range(1, training["epochs_done"] + 1))
    assert training["best_validation_nll"] == min(h["validation_nll"] for h in training["history"])


def test_loading_never_runs_pickled_code(tmp_path):
    """weights_only=True: a pickle that would call a function on load is refused, not executed."""
    marker = tmp_path / "ran"

    class Evil:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    path = tmp_path / "evil.pt"
    torch.save({"format": FORMAT, "payload": Evil()}, path)
    with pytest.raises(CheckpointError, match="not a generator checkpoint"):
        load_model(path)
    assert not marker.exists()


@pytest.mark.parametrize("make, message", [
    (lambda p: p.write_bytes(b""), "truncated or damaged|not a generator checkpoint"),
    (lambda p: p.write_text(json.dumps({"format": FORMAT})), "not a generator checkpoint"),
    (lambda p: p.write_bytes(pickle.dumps([1, 2, 3])), "not a generator checkpoint"),
    (lambda p: torch.save({"format": "something/else", "version": 1}, p), "its format is 'something/else'"),
    (lambda p: torch.save({"weights": torch.zeros(3)}, p), "no generator format tag"),
    (lambda p: torch.save({"format": FORMAT, "version": 99}, p), "version 99 is not supported"),
    (lambda p: torch.save({"format": FORMAT, "version": 1, "config": {}}, p), "not a complete generator checkpoint"),
])
def test_foreign_files_get_one_clear_message(tmp_path, make, message):
    path = tmp_path / "model.pt"
    make(path)
    with pytest.raises(CheckpointError, match=message):
        load_model(path)


def test_a_truncated_checkpoint_is_reported_as_such(tiny_model_path, tmp_path):
    path = tmp_path / "cut.pt"
    data = tiny_model_path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match=f"{path}: a truncated or damaged checkpoint"):
        load_model(path)


def test_weights_of_another_model_version_are_reported(tiny_model_path, tmp_path):
    data = read_checkpoint(tiny_model_path)
    state = dict(data["state_dict"])
    state.pop(next(iter(state)))
    state["a_parameter_from_the_future"] = torch.zeros(2)
    data["state_dict"] = state
    path = tmp_path / "other.pt"
    torch.save(data, path)
    with pytest.raises(CheckpointError, match="the weights do not fit this version's model"):
        load_model(path)


def test_missing_files_and_folders(tmp_path):
    with pytest.raises(CheckpointError, match="no such model file"):
        load_model(tmp_path / "nothing.pt")
    with pytest.raises(CheckpointError, match="is a folder"):
        load_model(tmp_path)
