"""Teacher forcing: the batched likelihood is a proper, order-consistent, permutation-invariant NLL."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from generator.dataset import read_dataset
from generator.encoding import encode, transition_nll
from generator.model import GraphGenerator, ModelConfig
from generator.transitions import AddEdge, decision_sequence
from generator.vocabulary import GeneratorVocabulary
from snippet.model import KeyframeDescription
from tests.short_samples import short_samples


@pytest.fixture(scope="module")
def setup(tiny_dataset):
    sequences = read_dataset(tiny_dataset)
    vocabulary = GeneratorVocabulary.from_sequences(sequences)
    torch.manual_seed(0)
    model = GraphGenerator(vocabulary, ModelConfig(hidden=16, rounds=2)).eval()
    pairs = [(s.snippet.keyframes, s.snippet.label) for s in sequences]
    return vocabulary, model, pairs


def test_nll_is_finite_positive_per_transition_and_differentiable(setup):
    vocabulary, model, pairs = setup
    batch = encode(vocabulary, pairs[:4], rng=0)
    nll = transition_nll(model.train(), batch)
    assert nll.shape == (sum(len(k) for k, _ in pairs[:4]),)
    assert torch.isfinite(nll).all() and (nll > 0).all()
    nll.sum().backward()
    untouched = [name for name, p in model.named_parameters() if p.grad is None or not p.grad.abs().sum() > 0]
    assert untouched == []
    model.zero_grad()
    model.eval()


def test_batching_does_not_change_a_sequence_nll(setup):
    vocabulary, model, pairs = setup
    orders = [[decision_sequence(a, b, rng=i)
               for i, (a, b) in enumerate(zip((KeyframeDescription(()), *k), k, strict=False))] for k, _ in pairs[:3]]
    with torch.no_grad():
        together = transition_nll(model, encode(vocabulary, pairs[:3], orders=orders)).tolist()
        alone = []
        for pair, order in zip(pairs[:3], orders, strict=True):
            alone += transition_nll(model, encode(vocabulary, [pair], orders=[order])).tolist()
    assert together == pytest.approx(alone, rel=1e-5, abs=1e-4)


def test_node_order_does_not_change_the_nll(setup):
    """Message passing is permutation-equivariant: reordering the nodes of every keyframe keeps the NLL."""
    vocabulary, model, pairs = setup
    keyframes, label = pairs[0]
    rng = np.random.default_rng(1)
    shuffled = tuple(KeyframeDescription(tuple(g.nodes[i] for i in rng.permutation(len(g.nodes))), g.edges)
                     for g in keyframes)
    frames = (KeyframeDescription(()), *keyframes)
    order = [decision_sequence(a, b, rng=k) for k, (a, b) in enumerate(zip(frames, keyframes, strict=False))]
    with torch.no_grad():
        a = transition_nll(model, encode(vocabulary, [(keyframes, label)], orders=[order]))
        b = transition_nll(model, encode(vocabulary, [(shuffled, label)], orders=[order]))
    assert a.tolist() == pytest.approx(b.tolist(), rel=1e-5, abs=1e-4)


def test_sampler_and_teacher_forcing_agree_on_the_probability_of_a_sample(setup, monkeypatch):
    """The sampler's log-probability of what it drew equals minus the teacher-forced NLL of the same decisions:
    the two code paths compute one distribution."""
    vocabulary, model, pairs = setup
    checked = off_support = 0
    for result in short_samples(model, pairs[0][1], monkeypatch):
        with torch.no_grad():
            nll = transition_nll(model, encode(vocabulary, [(result.keyframes, pairs[0][1])],
                                               orders=[result.decisions]))
        assert result.log_probability == pytest.approx(-float(nll.sum()), rel=1e-4, abs=1e-3)
        checked += 1
        support = set(vocabulary.triples_of(vocabulary.venue_of(pairs[0][1])))
        frames = {d: g for g, ds in zip(result.keyframes, result.decisions, strict=True) for d in ds}
        off_support += sum(isinstance(d, AddEdge) and (g.node(d.source).category, g.node(d.target).category,
                                                         d.category) not in support for d, g in frames.items())
    assert checked >= 3
    assert off_support >= 1  # the OTHER path (uniform among unseen triples) was exercised too


def test_a_one_choice_step_has_probability_one(setup):
    """From the empty G_0 the delete modules have no candidates: their STOP costs nothing."""
    vocabulary, model, pairs = setup
    g1 = pairs[0][0][0]
    batch = encode(vocabulary, [((g1,), pairs[0][1])], rng=0)
    assert (batch.dn_targets[0] == torch.tensor([0])).all()
    with torch.no_grad():
        full = float(transition_nll(model, batch)[0])
    assert math.isfinite(full) and full > 0
