"""Shared fixtures: a tiny simulated dataset and a tiny generator trained on it (seconds, not minutes)."""

from __future__ import annotations

import os

import pytest

from generator.data.synthetic import simulate
from generator.dataset import Sequence, write_dataset

TINY_LABELS = ("serve food", "take orders")

# an unforeseen error raises out of app.cli.main in the tests, as it did before main learnt to log it as a bug
# (tests/test_hostile.py turns this off where it tests that one-line report)
os.environ.setdefault("SNIPPET_TRACEBACK", "1")


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    """Restaurant sequences of two labels, 8 train / 2 validation / 2 test per label."""
    sequences = []
    for s in simulate("restaurant", sequences=12, seed=3):
        if s.snippet.label not in TINY_LABELS:
            continue
        index = int(s.id.rsplit("/", 1)[1])
        split = "train" if index < 8 else "validation" if index < 10 else "test"
        sequences.append(Sequence(s.id, split, s.snippet))
    path = tmp_path_factory.mktemp("tiny") / "tiny.jsonl"
    write_dataset(path, sequences)
    return path


@pytest.fixture(scope="session")
def tiny_model_path(tiny_dataset, tmp_path_factory):
    from generator.training import TrainingOptions, train

    path = tmp_path_factory.mktemp("model") / "tiny.pt"
    # without the spec's rules (generator.rules): the tests of rejected draws need a model that makes them
    train(tiny_dataset, path, TrainingOptions(epochs=3, hidden=16, batch=4, seed=0, rules=False), progress=False)
    return path


@pytest.fixture(scope="session")
def tiny_model(tiny_model_path):
    from generator.checkpoint import load_model

    return load_model(tiny_model_path)
