"""generator.header: a checkpoint's labels read without torch agree with the torch loader's, and anything it cannot
vouch for is left to that loader (None), never run."""

from __future__ import annotations

import io
import os
import pickle
import zipfile

import pytest

from generator.checkpoint import default_model_for, load_model, save_checkpoint
from generator.errors import CheckpointError, GenerationError
from generator.header import check_model_file, labels_of, read_header, shipped_model_for
from snippet.resources import shipped_models


@pytest.mark.parametrize("path", shipped_models(), ids=lambda p: p.name)
def test_the_header_gives_the_loaders_labels_and_vocabulary(path):
    model = load_model(path)
    assert labels_of(path) == model.labels
    assert read_header(path)["vocabulary"] == model.vocabulary.to_dict()


def test_a_saved_checkpoint_reads_back(tiny_model, tmp_path):
    path = tmp_path / "copy.pt"
    save_checkpoint(path, tiny_model.model, dict(tiny_model.info))
    header = read_header(path)
    assert header["config"] == tiny_model.model.config.to_dict() and labels_of(path) == tiny_model.labels


def test_the_shipped_model_for_a_label_is_the_one_the_loader_picks():
    for label in ("serve food", "cook onion soup"):
        assert shipped_model_for(label) == default_model_for(label).path
    with pytest.raises(GenerationError) as fast:
        shipped_model_for("juggle")
    assert str(fast.value).startswith("unknown activity 'juggle'; the default models know: 'barber service', ")


def _zip(tmp_path, payload: bytes, name: str = "archive/data.pkl"):
    path = tmp_path / "model.pt"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr(name, payload)
    return path


class _Runs:
    """A pickle that calls a function when it is loaded."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.mkdir, (self.marker,))


def test_a_pickle_that_would_run_code_is_refused_not_run(tmp_path):
    marker = tmp_path / "ran"
    path = _zip(tmp_path, pickle.dumps({"format": "activity-snippets/generator", "version": 1, "x": _Runs(marker)}))
    assert read_header(path) is None and labels_of(path) is None
    assert not marker.exists()


@pytest.mark.parametrize("payload", [
    pickle.dumps({"format": "something else", "version": 1, "vocabulary": {"labels": ["a"]}}),
    pickle.dumps({"format": "activity-snippets/generator", "version": 2, "vocabulary": {"labels": ["a"]}}),
    pickle.dumps({"format": "activity-snippets/generator", "version": 1, "vocabulary": {"labels": [1]}}),
    pickle.dumps(["not", "a", "dict"]),
    b"\x80\x04 not a pickle",
], ids=["another format", "another version", "labels not text", "a list", "garbage"])
def test_what_is_not_a_checkpoint_header_is_left_to_the_loader(tmp_path, payload):
    assert read_header(_zip(tmp_path, payload)) is None


def test_a_file_that_is_not_a_zip_or_not_a_file_is_left_to_the_loader(tmp_path):
    text = tmp_path / "notes.pt"
    text.write_text("hello", encoding="utf-8")
    assert read_header(text) is None and read_header(tmp_path) is None and read_header(tmp_path / "none.pt") is None
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("a/data.pkl", pickle.dumps({}))
        archive.writestr("b/data.pkl", pickle.dumps({}))
    two = tmp_path / "two.pt"
    two.write_bytes(buffer.getvalue())
    assert read_header(two) is None


def test_the_model_files_own_checks(tmp_path):
    with pytest.raises(CheckpointError, match="no such model file"):
        check_model_file(tmp_path / "none.pt")
    with pytest.raises(CheckpointError, match="is a folder, not a model file"):
        check_model_file(tmp_path)
    with pytest.raises(CheckpointError, match="not a regular file"):
        check_model_file(os.devnull)
