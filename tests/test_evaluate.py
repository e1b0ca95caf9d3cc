"""``snippet eval`` and its functions, with Markov models standing in for the generator; the CLI's bad input."""

import io
import json
import math
from functools import cache

import pytest

from app.cli import main
from generator.baselines import MarkovEditModel
from generator.data.synthetic import simulate
from generator.dataset import write_dataset
from generator.evaluate import (
    ALPHAS,
    REFERENCE,
    evaluate,
    fit_markov,
    format_report,
    generate,
    sequences_nll,
    split,
)


@cache
def data():
    return simulate("restaurant", 8, seed=11)


@cache
def markov(alpha: float = 0.01, seed: int = 0) -> MarkovEditModel:
    parts = split(data())
    return MarkovEditModel.fit(parts["train"], alpha=alpha, seed=seed, vocabulary=data())


def test_every_model_is_scored_on_the_same_orders():
    test = split(data())["test"]
    a = sequences_nll(markov(), test, seed=3)
    b = sequences_nll(markov(), test, seed=3)
    assert a == b and a.transitions == sum(len(s.snippet.keyframes) for s in test) and a.infinite == 0
    assert math.isfinite(a.per_transition) and a.skipped == 0
    # a model that knows fewer labels skips their sequences
    only = MarkovEditModel.fit([s for s in split(data())["train"] if s.snippet.label == "serve food"])
    partial = sequences_nll(only, test, seed=3)
    assert partial.skipped == sum(s.snippet.label != "serve food" for s in test)


def test_the_smoothing_is_chosen_on_the_validation_split():
    parts = split(data())
    model, score = fit_markov(parts["train"], parts["validation"], seed=0)
    assert model.alpha in ALPHAS
    scores = {}
    for alpha in ALPHAS:
        model.alpha = alpha
        scores[alpha] = sequences_nll(model, parts["validation"], 0).per_transition
    assert score == pytest.approx(min(scores.values()))
    assert fit_markov(parts["train"], [], seed=0)[1] is None


def test_generation_uses_the_same_seeds_for_every_model():
    labels = ["serve food", "take orders", "dance"]
    first = generate(markov(), labels, 3, seed=2)
    assert list(first) == ["serve food", "take orders"]  # a label the model does not know is left out
    assert first == generate(markov(), labels, 3, seed=2)
    assert first != generate(markov(), labels, 3, seed=4)


def test_evaluate_puts_models_and_the_reference_side_by_side():
    stream = io.StringIO()
    report = evaluate({"model": markov(0.1, seed=1)}, data(), samples=3, seed=0, stream=stream)
    assert list(report["results"]) == ["model", "Markov", REFERENCE]
    assert "model: test NLL" in stream.getvalue()  # the progress display
    for name, row in report["results"].items():
        if name != REFERENCE:
            assert row["sequences"] == 3 * 3 and row["nll_transitions"] > 0
            assert math.isfinite(row["nll_per_transition"])
        for key in ("ged_to_closest_training", "novelty", "uniqueness", "valid_keyframes", "label_accuracy"):
            assert 0.0 <= row[key] <= 1.0, (name, key)
    reference = report["results"][REFERENCE]
    # the real test sequences fit their spec, add items with a cause, and are recognised
    assert reference["valid_sequences"] == 1.0 and reference["uncaused_items"] == 0
    assert reference["label_accuracy"] >= 0.8
    assert reference["sequences"] == len(split(data())["test"])
    again = evaluate({"model": markov(0.1, seed=1)}, data(), samples=3, seed=0, show_progress=False)
    assert json.dumps(again, default=str) == json.dumps(report, default=str)
    text = format_report(report, "data.jsonl")
    assert "NLL per transition" in text and "Markov" in text and REFERENCE in text
    assert "|V| + |E| of both sequences" in text


def test_evaluate_needs_a_train_and_a_test_split():
    train_only = [s for s in data() if s.split == "train"]
    with pytest.raises(Exception, match="no test split"):
        evaluate({}, train_only, samples=1, show_progress=False)
    test_only = [s for s in data() if s.split == "test"]
    with pytest.raises(Exception, match="no train split"):
        evaluate({}, test_only, samples=1, show_progress=False)


# -- the command line --------------------------------------------------------------------------------------


def cli(arguments) -> int:
    """The exit code of ``snippet ARGUMENTS`` (argparse's own errors exit through SystemExit)."""
    try:
        return main(arguments)
    except SystemExit as exit_:
        return exit_.code


@pytest.fixture
def dataset(tmp_path):
    path = tmp_path / "data.jsonl"
    write_dataset(path, data())
    return path


def test_the_command_evaluates_the_baseline_and_writes_json(dataset, tmp_path, capsys):
    out = tmp_path / "report.json"
    assert main(["eval", "--data", str(dataset), "--samples", "2", "--seed", "1", "--json", str(out)]) == 0
    captured = capsys.readouterr()
    assert "Markov" in captured.out and "test data" in captured.out
    assert "Markov: test NLL" in captured.err
    report = json.loads(out.read_text())
    assert report["results"]["Markov"]["sequences"] == 6
    assert main(["eval", "--data", str(dataset), "--samples", "2", "--seed", "1", "--json", str(out)]) == 0
    assert json.loads(out.read_text()) == report
    assert capsys.readouterr().out == captured.out


def test_bad_input_is_one_message_and_exit_code_2(dataset, tmp_path, capsys):
    cases = [
        (["--data", str(tmp_path / "missing.jsonl")], "missing.jsonl"),
        (["--data", str(dataset), "--model", str(tmp_path / "none.pt")], "none.pt: no such model file (--model)"),
        (["--data", str(dataset), "--ablation", str(tmp_path / "none.pt")], "(--ablation)"),
        (["--data", str(dataset), "--json", str(tmp_path)], "is a folder"),
        (["--data", str(dataset), "--samples", "0"], "must be at least 1"),
    ]
    corrupt = tmp_path / "corrupt.jsonl"
    corrupt.write_text('{"format": "activity-snippets/dataset", "version": 1\n')
    cases.append((["--data", str(corrupt)], "corrupt.jsonl:1"))
    no_test = tmp_path / "no-test.jsonl"
    write_dataset(no_test, [s for s in data() if s.split != "test"])
    cases.append((["--data", str(no_test)], "no-test.jsonl: the dataset has no test split"))
    for arguments, message in cases:
        code = cli(["eval", *arguments])
        err = capsys.readouterr().err
        assert code == 2, arguments
        assert message in err, (arguments, err)
        assert "Traceback" not in err


def test_a_file_that_is_not_a_checkpoint(tmp_path, dataset, capsys):
    pytest.importorskip("generator.checkpoint")
    bad = tmp_path / "model.pt"
    bad.write_bytes(b"not a checkpoint")
    assert main(["eval", "--data", str(dataset), "--model", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err



def test_a_generator_is_reported_alone_and_with_the_sampling_rules(tiny_model_path, tiny_dataset, tmp_path, capsys):
    """`snippet eval` samples the model two ways, side by side: alone (what it learnt, with its spec's rules) and
    with the sampler's rules mined from the training data; one model, so one test NLL."""
    out = tmp_path / "report.json"
    assert main(["eval", "--model", str(tiny_model_path), "--data", str(tiny_dataset), "--samples", "3",
                 "--max-keyframes", "5", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert list(report["results"]) == ["model alone", "model + rules", "Markov", REFERENCE]
    alone, ruled = report["results"]["model alone"], report["results"]["model + rules"]
    assert alone["nll_per_transition"] == ruled["nll_per_transition"]
    assert alone["sequences"] == ruled["sequences"] == 6
    header = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("metric"))
    assert "model alone" in header and "model + rules" in header
