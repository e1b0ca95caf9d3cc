"""``snippet eval``: the generator against its baselines on a dataset's held-out test split (issue 5).

For every model (the generator's checkpoint, optionally its ablation without the temporal module, and the
Markov baseline over edit operations fitted here on the train split, :mod:`generator.baselines`) — each
generator twice, sampled *alone* (``restrict=False``: what it learnt and its spec's rules, :mod:`generator.rules`)
and *with rules* (the sampler's rules mined from the training support, :mod:`generator.sampling`, as every
command samples):

- the negative log-likelihood per transition of the test sequences (:class:`generator.protocol.SequenceModel`;
  the same random decision order for every model: one seeded generator per test sequence);
- for N sequences generated per activity label (the same seeds for every model), the mean normalised graph
  edit distance to the closest training sequence of the label and of the same length
  (:meth:`generator.metrics.EditDistance.sequences`: Σ_k GED / Σ_k (|V| + |E| of both), in [0, 1]), novelty,
  uniqueness, validity against the venue's shipped spec, causality of added items and label recognisability
  (a logistic regression trained on the real training sequences);
- the same sample metrics of the real test sequences as the reference column.

Everything is deterministic for a seed; the progress display goes to stderr.
"""

from __future__ import annotations

import math
import textwrap
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from dsl.spec import load_spec
from generator.baselines import MarkovEditModel
from generator.metrics import (
    CausalityReport,
    EditDistance,
    LabelClassifier,
    StructureIndex,
    ValidityReport,
    causality,
    mean_closest_distance,
    validity,
)
from generator.protocol import SequenceModel
from snippet.errors import UserError
from snippet.progress import ProgressBar
from snippet.resources import shipped_spec
from snippet.text import format_table

ALPHAS = (1.0, 0.1, 0.01, 0.001)  # the Markov baseline's smoothing, chosen on the validation split
DEFAULT_ALPHA = 0.01  # when there is no validation split
REFERENCE = "test data"


@dataclass(frozen=True)
class NLLResult:
    """Test-split NLL of one model: the total over the scored transitions and how many were scored."""

    total: float
    transitions: int
    infinite: int  # transitions the model gives probability zero (counted in ``transitions``)
    skipped: int  # test sequences whose label the model does not know

    @property
    def per_transition(self) -> float:
        return self.total / self.transitions if self.transitions else math.nan


def split(sequences) -> dict[str, list]:
    """Sequences by split name (train, validation, test)."""
    out: dict[str, list] = {"train": [], "validation": [], "test": []}
    for sequence in sequences:
        out[sequence.split].append(sequence)
    return out


def sequences_nll(model: SequenceModel, sequences, seed: int = 0, progress: Callable[[int], None] | None = None,
             ) -> NLLResult:
    """NLL per transition of ``sequences``; sequence i's decision orders come from ``default_rng([seed, 0, i])``,
    so every model is scored on the same orders when it draws them with ``decision_sequence``."""
    total, transitions, infinite, skipped = 0.0, 0, 0, 0
    for i, sequence in enumerate(sequences):
        snippet = sequence.snippet
        if snippet.label not in model.labels:
            skipped += 1
        else:
            values = model.transition_nll(snippet.keyframes, snippet.label, np.random.default_rng([seed, 0, i]))
            total += sum(values)
            transitions += len(values)
            infinite += sum(not math.isfinite(v) for v in values)
        if progress is not None:
            progress(i + 1)
    return NLLResult(total, transitions, infinite, skipped)


def fit_markov(train, validation, seed: int = 0, vocabulary=None) -> tuple[MarkovEditModel, float | None]:
    """The Markov baseline on ``train`` with the smoothing of :data:`ALPHAS` that scores ``validation`` best
    (NLL per transition); :data:`DEFAULT_ALPHA` without validation sequences. Returns (model, validation NLL)."""
    model = MarkovEditModel.fit(train, alpha=DEFAULT_ALPHA, seed=seed, vocabulary=vocabulary)
    known = [s for s in validation if s.snippet.label in model.labels]
    if not known:
        return model, None
    best = None
    for alpha in ALPHAS:
        model.alpha = alpha
        score = sequences_nll(model, known, seed).per_transition
        if best is None or score < best[1]:
            best = (alpha, score)
    model.alpha = best[0]
    return model, best[1]


def generate(model: SequenceModel, labels: Sequence[str], samples: int, seed: int = 0, max_keyframes: int = 20,
             progress: Callable[[int], None] | None = None) -> dict[str, list]:
    """``samples`` sequences per label the model knows; sample j of ``labels[l]`` uses
    ``default_rng([seed, 1, l, j])``, the same for every model."""
    out: dict[str, list] = {}
    done = 0
    for index, label in enumerate(labels):
        if label not in model.labels:
            continue
        out[label] = []
        for j in range(samples):
            rng = np.random.default_rng([seed, 1, index, j])
            out[label].append(list(model.sample(label, rng, max_keyframes=max_keyframes)))
            done += 1
            if progress is not None:
                progress(done)
    return out


@dataclass
class SampleMetrics:
    """The metrics of a set of sequences per label (generated ones, or the real test sequences)."""

    sequences: int = 0
    empty: int = 0  # sequences without a keyframe (no distance, no structure)
    compared: int = 0  # the sequences distance, novelty and uniqueness are over
    keyframes: int = 0
    distances: list = field(default_factory=list)
    other_length: int = 0
    novel: int = 0
    distinct: int = 0
    validity: ValidityReport | None = None
    causality: CausalityReport | None = None
    no_spec: list = field(default_factory=list)  # labels whose venue has no shipped spec
    correct: int = 0
    classified: int = 0

    @property
    def ged(self) -> float:
        finite = [d for d in self.distances if not math.isnan(d)]
        return float(np.mean(finite)) if finite else math.nan

    def to_dict(self) -> dict:
        v, c = self.validity, self.causality
        n = self.compared
        return {
            "sequences": self.sequences, "empty": self.empty, "compared": self.compared,
            "mean_keyframes": self.keyframes / self.sequences if self.sequences else math.nan,
            "ged_to_closest_training": self.ged, "ged_other_length": self.other_length,
            "novelty": self.novel / n if n else math.nan, "uniqueness": self.distinct / n if n else math.nan,
            "valid_keyframes": v.keyframe_rate if v else math.nan,
            "valid_sequences": v.sequence_rate if v else math.nan,
            "invalid_reasons": dict(v.reasons.most_common()) if v else {},
            "added_items": c.added if c else 0, "uncaused_items": c.uncaused if c else 0,
            "causality_violations": c.rate if c else math.nan,
            "uncaused_categories": dict(c.categories.most_common()) if c else {},
            "label_accuracy": self.correct / self.classified if self.classified else math.nan,
            "labels_without_spec": self.no_spec,
        }


def sample_metrics(by_label: Mapping[str, list], train_by_label: Mapping[str, list], specs: Mapping[str, object],
                   classifier: LabelClassifier, distance_by_label: Mapping[str, list] | None = None,
                   progress: Callable[[int], None] | None = None, distances: EditDistance | None = None,
                   structures: dict | None = None) -> SampleMetrics:
    """Distance, novelty, uniqueness, validity, causality and label accuracy of sequences grouped by label.

    ``train_by_label``: the training keyframe sequences per label; ``specs``: the checked spec per label (or
    None). ``distance_by_label``: the sequences to use for distance, novelty and uniqueness when they are a
    subset (the reference column); by default ``by_label`` itself. ``distances`` and ``structures`` (label ->
    :class:`StructureIndex` of its training sequences, filled as needed) are caches to share between calls.
    """
    structures = {} if structures is None else structures
    out = SampleMetrics()
    valid = ValidityReport(0, 0, 0, 0, Counter())
    caused = CausalityReport(0, 0, Counter())
    have_spec = False
    done = 0
    for label, sequences in by_label.items():
        nonempty = [s for s in sequences if len(s)]
        out.sequences += len(sequences)
        out.empty += len(sequences) - len(nonempty)
        out.keyframes += sum(len(s) for s in sequences)
        compared = [s for s in (distance_by_label or {}).get(label, nonempty) if len(s)]
        out.compared += len(compared)
        training = train_by_label.get(label, [])
        report = mean_closest_distance(compared, training, distances)
        out.distances.extend(report.distances)
        out.other_length += report.other_length
        index = structures.get(label)
        if index is None:
            index = structures[label] = StructureIndex(training)
        out.novel += sum(s not in index for s in compared)
        out.distinct += StructureIndex(compared).classes
        spec = specs.get(label)
        if spec is None:
            out.no_spec.append(label)
        else:
            have_spec = True
            v, c = validity(spec, nonempty), causality(spec, nonempty)
            valid = ValidityReport(valid.keyframes + v.keyframes, valid.valid_keyframes + v.valid_keyframes,
                                   valid.sequences + v.sequences, valid.valid_sequences + v.valid_sequences,
                                   valid.reasons + v.reasons)
            caused = CausalityReport(caused.added + c.added, caused.uncaused + c.uncaused,
                                     caused.categories + c.categories)
        out.correct += sum(p == label for p in classifier.predict(nonempty))
        out.classified += len(nonempty)
        done += 1
        if progress is not None:
            progress(done)
    if have_spec:
        out.validity, out.causality = valid, caused
    return out


def _specs_for(sequences, given: Sequence = ()) -> tuple[dict[str, object], dict[str, str]]:
    """The spec of each label's venue (its most common venue in ``sequences``): the one of ``given`` (checked
    specs, the user's own) whose ``venue`` it is, else the shipped one; labels whose venue has neither map to
    None, with the reason. A given spec of a venue no sequence has is a :class:`UserError`."""
    venues: dict[str, Counter] = {}
    for sequence in sequences:
        venues.setdefault(sequence.snippet.label, Counter())[sequence.snippet.venue] += 1
    seen = sorted({venue for counter in venues.values() for venue in counter})
    loaded: dict[str, object] = {}
    for spec in given:
        if spec.venue not in seen:
            raise UserError(f"{spec.path}: the spec is of venue {spec.venue!r}, which no sequence of the dataset "
                            f"has; its venues: {', '.join(repr(v) for v in seen)}")
        if spec.venue in loaded:
            raise UserError(f"{spec.path}: a second spec of venue {spec.venue!r} (the first: "
                            f"{loaded[spec.venue].path})")
        loaded[spec.venue] = spec
    specs, notes = {}, {}
    for label, counter in sorted(venues.items()):
        venue = counter.most_common(1)[0][0]
        if venue not in loaded:
            try:
                loaded[venue] = load_spec(shipped_spec(venue))
            except UserError as error:
                loaded[venue] = None
                notes[venue] = str(error)
        specs[label] = loaded[venue]
    return specs, notes


def evaluate(models: Mapping[str, SequenceModel], sequences, samples: int = 20, seed: int = 0,
             max_keyframes: int = 20, markov: bool = True, show_progress: bool = True, stream=None,
             specs: Sequence = (), reference: bool = True) -> dict:
    """Evaluate ``models`` (name -> model) and, with ``markov``, the Markov baseline fitted on the train split;
    returns the report as plain data (see :func:`format_report`); ``reference=False`` leaves out the test data
    column. ``specs``: checked specs (the user's own venues) that judge validity and causality for their venue
    instead of the shipped ones. Raises
    :class:`UserError` for a dataset without a train or a test split, or a spec of a venue it does not have."""
    parts = split(sequences)
    if not parts["test"]:
        raise UserError("the dataset has no test split (no sequence with split 'test'): nothing held out to "
                        "evaluate on")
    if not parts["train"]:
        raise UserError("the dataset has no train split (no sequence with split 'train'): the Markov baseline, "
                        "the distance to the training data and the label classifier need one")

    specs, notes = _specs_for(sequences, tuple(specs))  # a spec of a venue the data lacks: before any work

    def bar(total: int, label: str):
        if not show_progress:
            return None, lambda done: None
        progress = ProgressBar(total, label, stream=stream)
        return progress, progress.update

    models = dict(models)
    report: dict = {"seed": seed, "samples_per_label": samples, "max_keyframes": max_keyframes,
                    "splits": {name: len(items) for name, items in parts.items()}}
    if markov:
        markov_model, validation_nll = fit_markov(parts["train"], parts["validation"], seed, vocabulary=sequences)
        models["Markov"] = markov_model
        report["markov"] = {"alpha": markov_model.alpha, "validation_nll_per_transition": validation_nll,
                            "alphas_tried": list(ALPHAS) if validation_nll is not None else [DEFAULT_ALPHA]}
    labels = sorted({s.snippet.label for s in parts["train"]})
    report["labels"] = labels
    train_by_label: dict[str, list] = {}
    for s in parts["train"]:
        train_by_label.setdefault(s.snippet.label, []).append(s.snippet.keyframes)
    report["spec_notes"] = notes
    report["specs"] = {label: spec.path for label, spec in specs.items() if spec is not None}
    classifier = LabelClassifier.fit([s.snippet.keyframes for s in parts["train"]],
                                     [s.snippet.label for s in parts["train"]])
    caches = {"distances": EditDistance(), "structures": {}}  # the training side, prepared once for all
    results: dict[str, dict] = {}
    scored: dict[int, NLLResult] = {}  # one model sampled two ways (alone, with rules) has one likelihood
    for name, model in models.items():
        key = id(getattr(model, "model", model))
        if key not in scored:
            progress, update = bar(len(parts["test"]), f"{name}: test NLL")
            scored[key] = sequences_nll(model, parts["test"], seed, update)
            if progress:
                progress.close()
        nll = scored[key]
        known = [label for label in labels if label in model.labels]
        progress, update = bar(len(known) * samples, f"{name}: sampling")
        generated = generate(model, labels, samples, seed, max_keyframes, update)
        if progress:
            progress.close()
        progress, update = bar(len(known), f"{name}: metrics")
        metrics = sample_metrics(generated, train_by_label, specs, classifier, progress=update, **caches)
        if progress:
            progress.close()
        results[name] = {"nll_per_transition": nll.per_transition, "nll_transitions": nll.transitions,
                         "nll_infinite": nll.infinite, "nll_skipped_sequences": nll.skipped,
                         "labels_unknown": [label for label in labels if label not in model.labels],
                         **metrics.to_dict()}
    report["results"] = results
    if not reference:
        return report
    # the reference: the real test sequences (distance, novelty, uniqueness on a seeded subset of N per label)
    test_by_label: dict[str, list] = {}
    for s in parts["test"]:
        if s.snippet.label in train_by_label:
            test_by_label.setdefault(s.snippet.label, []).append(s.snippet.keyframes)
    subset = {}
    for index, (label, items) in enumerate(sorted(test_by_label.items())):
        rng = np.random.default_rng([seed, 2, index])
        chosen = sorted(rng.choice(len(items), size=min(samples, len(items)), replace=False))
        subset[label] = [items[i] for i in chosen]
    progress, update = bar(len(test_by_label), f"{REFERENCE}: metrics")
    reference = sample_metrics(test_by_label, train_by_label, specs, classifier, distance_by_label=subset,
                               progress=update, **caches)
    if progress:
        progress.close()
    results[REFERENCE] = {"nll_per_transition": math.nan, "nll_transitions": 0, "nll_infinite": 0,
                          "nll_skipped_sequences": 0, "labels_unknown": [], **reference.to_dict()}
    report["results"] = results
    return report


# -- output ------------------------------------------------------------------------------------------------


def _percent(x: float) -> str:
    return "n/a" if x is None or math.isnan(x) else f"{100 * x:.1f}%"


def _number(x: float, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    return "inf" if math.isinf(x) else f"{x:.{digits}f}"


ROWS = (
    ("NLL per transition (nats, test)", lambda r: _number(r["nll_per_transition"])),
    ("test transitions scored", lambda r: str(r["nll_transitions"]) if r["nll_transitions"] else "n/a"),
    ("sequences (keyframes each, mean)", lambda r: f"{r['sequences']} ({_number(r['mean_keyframes'], 1)})"),
    ("GED to closest training (0-1)", lambda r: _number(r["ged_to_closest_training"])),
    ("  compared at another length", lambda r: str(r["ged_other_length"])),
    ("novelty", lambda r: _percent(r["novelty"])),
    ("uniqueness", lambda r: _percent(r["uniqueness"])),
    ("valid keyframes", lambda r: _percent(r["valid_keyframes"])),
    ("valid sequences", lambda r: _percent(r["valid_sequences"])),
    ("added items without cause", lambda r: f"{_percent(r['causality_violations'])} "
                                            f"({r['uncaused_items']}/{r['added_items']})"),
    ("label accuracy", lambda r: _percent(r["label_accuracy"])),
)


def format_report(report: dict, data: str = "") -> str:
    """The report as text: one table, models side by side, then the notes."""

    results = report["results"]
    names = list(results)
    splits = report["splits"]
    lines = [f"{data}: {splits['train']} train, {splits['validation']} validation, {splits['test']} test "
             f"sequences; {report['samples_per_label']} generated sequences per label "
             f"({', '.join(report['labels'])}), seed {report['seed']}"]
    if "markov" in report:
        m = report["markov"]
        chosen = (f"chosen on the validation split from {', '.join(map(str, m['alphas_tried']))}"
                  if m["validation_nll_per_transition"] is not None else "no validation split: the default")
        lines.append(f"Markov baseline: fitted on the train split, smoothing alpha {m['alpha']:g} ({chosen})")
    lines.append("")
    rows = [[title, *(fn(results[name]) for name in names)] for title, fn in ROWS]
    lines.append(format_table(["metric", *names], rows))
    notes = ["GED: per keyframe, a bipartite node assignment then unit-cost node and edge edits; a sequence's "
             "distance is the sum of its keyframes' GED over the sum of |V| + |E| of both sequences (0 = identical, "
             "at most 1), to the closest training sequence of the label with the same length (the closest length, "
             "truncated to the shorter, when none has it).",
             "Added items without cause: movable items added after the first keyframe that are neither carried by a "
             "character nor at a source that produces them (the spec's `produces`)."]
    reference = results.get(REFERENCE)
    if reference is not None:
        notes.append(f"{REFERENCE}: the test split; GED, novelty and uniqueness on {reference['compared']} of its "
                     "sequences (a seeded draw of N per label), the other rows on all of them.")
    if len(report["labels"]) == 1:
        notes.append("One activity label: label accuracy is 100% by construction.")
    lines.append("")
    lines.extend(textwrap.fill(note, 110, subsequent_indent="  ") for note in notes)
    for name in names:
        r = results[name]
        notes = []
        if r["invalid_reasons"]:
            top = list(r["invalid_reasons"].items())[:3]
            notes.append("invalid: " + "; ".join(f"{reason} ({n} keyframes)" for reason, n in top))
        if r["uncaused_categories"]:
            notes.append("without cause: " + ", ".join(f"{c} {n}" for c, n in r["uncaused_categories"].items()))
        if r["labels_unknown"]:
            notes.append("labels it does not know: " + ", ".join(r["labels_unknown"]))
        if r["nll_infinite"]:
            notes.append(f"{r['nll_infinite']} test transitions with probability zero")
        if r["nll_skipped_sequences"]:
            notes.append(f"{r['nll_skipped_sequences']} test sequences of unknown labels not scored")
        if r["empty"]:
            notes.append(f"{r['empty']} generated sequences without keyframes")
        if r["labels_without_spec"]:
            notes.append("no spec of their venue, shipped or given (no validity, causality) for: "
                         + ", ".join(r["labels_without_spec"]))
        for note in notes:
            lines.append(textwrap.fill(f"{name}: {note}", 110, subsequent_indent="  "))
    return "\n".join(lines)


def json_safe(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.floating | np.integer):
        return json_safe(value.item())
    return value
