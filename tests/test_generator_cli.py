"""`snippet train` and `snippet generate` end to end: files, messages, exit codes."""

from __future__ import annotations

import json

import pytest

from app.cli import main
from generator.checkpoint import default_model_for, load_model
from generator.errors import GenerationError
from snippet.io import read_snippet
from snippet.resources import shipped_models


def test_train_writes_a_loadable_checkpoint_that_records_its_command(tiny_dataset, tmp_path, capsys):
    out = tmp_path / "m.pt"
    argv = ["train", "--data", str(tiny_dataset), "--out", str(out), "--epochs", "1", "--hidden", "8", "--quiet"]
    assert main(argv) == 0
    assert "best validation NLL" in capsys.readouterr().out
    model = load_model(out)
    assert model.info["command"] == ["snippet", *argv]
    assert set(model.labels) == {"serve food", "take orders"}


def test_generate_writes_a_keyframe_file_the_same_way_for_the_same_seed(tiny_model_path, tmp_path, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for out in (a, b):
        assert main(["generate", "--model", str(tiny_model_path), "--activity", "serve food", "--seed", "5",
                     "-o", str(out)]) == 0
    assert a.read_bytes() == b.read_bytes()
    snippet = read_snippet(a)
    assert snippet.label == "serve food" and snippet.venue == "restaurant" and snippet.poses is None
    assert 1 <= len(snippet.keyframes) <= 20
    assert "keyframes" in capsys.readouterr().out


def test_generate_completes_a_partial_graph(tiny_model_path, tmp_path):
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps({"format": "activity-snippets/snippet", "version": 1, "label": "serve food",
                                   "venue": "restaurant", "keyframes": [{"nodes": [
                                       {"id": "t", "category": "table", "fixed": True},
                                       {"id": "guest", "category": "customer", "fixed": True}]}]}))
    out = tmp_path / "out.json"
    assert main(["generate", "--model", str(tiny_model_path), "--activity", "serve food", "--init", str(partial),
                 "-o", str(out), "--max-keyframes", "4"]) == 0
    for frame in read_snippet(out).keyframes:
        assert "t" in frame and "guest" in frame and frame.node("t").fixed


@pytest.mark.parametrize("extra, message", [
    (["--activity", "juggling"], "unknown activity label 'juggling'; this model knows: 'serve food', 'take orders'"),
    (["--activity", "serve food", "--temperature", "-1"], "argument --temperature: must be at least 0.01"),
])
def test_generate_refuses_bad_requests_with_one_message(tiny_model_path, tmp_path, capsys, extra, message):
    out = tmp_path / "out.json"
    try:
        code = main(["generate", "--model", str(tiny_model_path), "-o", str(out), *extra])
    except SystemExit as usage:  # argparse's own checks of an option
        code = usage.code
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_generate_reports_a_partial_graph_with_unknown_categories(tiny_model_path, tmp_path, capsys):
    partial = tmp_path / "partial.json"
    frame = {"nodes": [{"id": "u", "category": "unicorn"}]}
    partial.write_text(json.dumps({"format": "activity-snippets/snippet", "version": 1, "label": "serve food",
                                   "venue": "restaurant", "keyframes": [frame]}))
    assert main(["generate", "--model", str(tiny_model_path), "--activity", "serve food", "--init", str(partial),
                 "-o", str(tmp_path / "o.json")]) == 2
    err = capsys.readouterr().err
    assert f"{partial}: the partial graph: node 'u' has category 'unicorn'" in err


def test_generate_with_a_model_that_is_not_one(tmp_path, capsys):
    bogus = tmp_path / "model.pt"
    bogus.write_text("hello")
    assert main(["generate", "--model", str(bogus), "--activity", "x", "-o", str(tmp_path / "o.json")]) == 2
    assert "not a generator checkpoint" in capsys.readouterr().err


def test_train_refuses_a_missing_dataset_and_a_bad_device(tiny_dataset, tmp_path, capsys):
    assert main(["train", "--data", str(tmp_path / "none.jsonl"), "--out", str(tmp_path / "m.pt")]) == 2
    assert "none.jsonl" in capsys.readouterr().err
    assert main(["train", "--data", str(tiny_dataset), "--out", str(tmp_path / "m.pt"), "--device", "cuda:7"]) == 2
    assert "--device cuda:7" in capsys.readouterr().err
    assert not (tmp_path / "m.pt").exists()


@pytest.mark.skipif(not shipped_models(), reason="no shipped models yet (make models)")
def test_the_shipped_models_know_every_paper_label():
    for label in ("serve food", "take orders", "serve wine", "front desk reception", "barber service",
                  "presentation", "cook onion soup"):
        assert label in default_model_for(label).labels
    with pytest.raises(GenerationError, match="unknown activity 'juggling'; the default models know: .*'serve food'"):
        default_model_for("juggling")
