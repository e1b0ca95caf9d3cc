"""The Markov baseline over edit operations: a normalised probability model over the generator's decision
stream, whose samples are graphs the transitions can score."""

import math
from functools import cache
from itertools import product

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from generator.baselines import AE, AN, DE, DN, EditState, MarkovEditModel
from generator.data.synthetic import simulate
from generator.dataset import Sequence
from generator.protocol import SequenceModel
from generator.transitions import AddEdge, AddNode, DeleteEdge, DeleteNode, decision_sequence
from snippet.model import KeyframeDescription as G
from snippet.model import Snippet


@cache
def data():
    return simulate("restaurant", 10, seed=5)


@cache
def model(alpha: float = 0.01) -> MarkovEditModel:
    sequences = data()
    return MarkovEditModel.fit([s for s in sequences if s.split == "train"], alpha=alpha, vocabulary=sequences)


def test_it_is_a_sequence_model_and_scores_every_transition():
    m = model()
    assert isinstance(m, SequenceModel)
    assert m.labels == ("serve food", "serve wine", "take orders")
    for i, s in enumerate(s for s in data() if s.split != "train"):
        nll = m.transition_nll(s.snippet.keyframes, s.snippet.label, rng=i)
        assert len(nll) == len(s.snippet.keyframes)
        assert all(math.isfinite(x) and x > 0 for x in nll)
        assert nll == m.transition_nll(s.snippet.keyframes, s.snippet.label, rng=i)  # same seed, same orders


def test_training_sequences_score_better_than_shuffled_ones():
    # the model has learnt something: a training sequence is likelier than its keyframes in reverse order
    m = model()
    train = [s for s in data() if s.split == "train" and len(s.snippet.keyframes) > 3]
    better = sum(sum(m.transition_nll(s.snippet.keyframes, s.snippet.label, 0))
                 < sum(m.transition_nll(s.snippet.keyframes[::-1], s.snippet.label, 0)) for s in train)
    assert better >= 0.9 * len(train)


def test_unknown_labels_and_categories():
    m = model()
    with pytest.raises(ValueError, match="unknown activity label 'dance'.*serve food"):
        m.transition_nll([G(())], "dance", 0)
    with pytest.raises(ValueError, match="unknown activity label"):
        m.sample("dance", 0)
    strange = [G.build([("d", "dragon")]), G.build([("d", "dragon"), ("c", "customer")])]
    assert m.transition_nll(strange, "serve food", 0) == [math.inf, math.inf]
    with pytest.raises(ValueError, match="alpha must be positive"):
        MarkovEditModel.fit(data(), alpha=0)


def _tiny_model() -> MarkovEditModel:
    """One node category and one status, at most one node: every transition has a single decision order."""
    a = G.build([("x", "a")])
    s = G.build([("x", "a")], [("x", "x", "s")])
    seqs = [(a, s), (s,), (a, G(()), s), (G(()), a)]
    model = MarkovEditModel.fit([Sequence(f"q{i}", "train", Snippet("l", "v", f, source="t"))
                                 for i, f in enumerate(seqs)], alpha=0.5)
    model.max_nodes = 1
    return model


def test_all_outcomes_of_one_step_sum_to_one():
    m = _tiny_model()
    empty, bare, busy = G(()), G.build([("x", "a")]), G.build([("x", "a")], [("x", "x", "s")])
    renamed = [G.build([("y", "a")]), G.build([("y", "a")], [("y", "y", "s")])]
    # the first transition (from G_0, always "continue"): every possible G_1
    assert sum(math.exp(-m.transition_nll([g1, g1], "l", 0)[0]) for g1 in (empty, bare, busy)) == \
        pytest.approx(1.0)
    # a later transition: every next keyframe (keep, delete and add a node, change the status), or the end
    for g in (empty, bare, busy):
        nexts = [empty, bare, busy] + (renamed if len(g.nodes) else [])
        steps = [m.transition_nll([g, g2, g2], "l", 0)[1] for g2 in nexts]
        ends = [m.transition_nll([g, g2], "l", 0)[1] for g2 in nexts]
        p_end = math.exp(steps[0] - ends[0])  # the final "end" is folded into the last transition
        assert all(math.exp(s - e) == pytest.approx(p_end) for s, e in zip(steps, ends, strict=True))
        assert sum(math.exp(-s) for s in steps) + p_end == pytest.approx(1.0)


def _concrete_decisions(state: EditState, phase: str, model: MarkovEditModel):
    """Every decision a phase could take in this state, enumerated from the graph itself (STOP excluded)."""
    cats = model.node_categories
    nodes = {v: cats[c] for v, c in state.nodes.items()}
    if phase == DN:
        return [DeleteNode(v) for v in nodes if v not in state.fixed_nodes]
    if phase == DE:
        return [DeleteEdge(s, t, c) for (s, t), cs in state.edges.items() for c in cs]
    if phase == AN:
        return [AddNode("new", c) for c in cats]
    out = []
    for u, v in product(nodes, nodes):
        for c in (model.statuses if u == v else model.interactions):
            if c not in state.edges.get((u, v), ()) and (u, v, c) not in state.deleted:
                out.append(AddEdge(u, v, c))
    return out


def test_each_decision_distribution_sums_to_one_over_concrete_choices():
    m = model(0.1)
    s = next(s for s in data() if s.split == "train" and len(s.snippet.keyframes) > 4)
    frames = s.snippet.keyframes
    for k in (1, 3):
        before, after = frames[k], frames[k + 1]
        state = EditState(m, before)
        previous = ("add edge", m.sizes[AE] - 1)
        checked = 0
        decisions = decision_sequence(before, after, 0)
        for phase in (DN, DE, AN, AE):
            total = math.exp(m.log_probability(s.snippet.label, previous, m.sizes[phase] - 1, state.feasible(phase)))
            for d in _concrete_decisions(state, phase, m):
                graph = state.graph()
                if isinstance(d, AddNode):
                    index = m.node_index[d.category]
                else:
                    index = m.token_of(d, graph, graph)[1]
                total += math.exp(m.log_probability(s.snippet.label, previous, index, state.feasible(phase))
                                  - math.log(state.candidates(phase, index)))
            assert total == pytest.approx(1.0), phase
            checked += 1
            # move on as the data does: its decisions of this phase
            for d in [d for d in decisions if {DeleteNode: DN, DeleteEdge: DE, AddNode: AN, AddEdge: AE}[type(d)]
                      == phase]:
                index = m.token_of(d, before, after)[1]
                state.apply(d, index)
                previous = (phase, index)
            previous = (phase, m.sizes[phase] - 1)  # and its STOP
        assert checked == 4


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["serve food", "serve wine", "take orders"]),
       st.booleans(), st.sampled_from([0.5, 1.0, 2.0]))
def test_samples_are_graphs_the_transitions_score(seed, label, support, temperature):
    m = model()
    frames = m.sample(label, seed, temperature=temperature, max_keyframes=12, support=support)
    assert 1 <= len(frames) <= 12
    for g in frames:
        for edge in g.edges:
            allowed = m.statuses if edge.is_self else m.interactions
            assert set(edge.categories) <= set(allowed)
        assert len(g.nodes) <= m.max_nodes
    nll = m.transition_nll(frames, label, seed)
    assert len(nll) == len(frames) and all(math.isfinite(x) for x in nll)
    assert m.sample(label, seed, temperature=temperature, max_keyframes=12, support=support) == frames


def test_sampling_within_the_support_keeps_each_label_to_its_categories():
    m = model()
    seen = {label: set() for label in m.labels}
    for s in data():
        if s.split == "train":
            seen[s.snippet.label].update(n.category for g in s.snippet.keyframes for n in g.nodes)
    for label in m.labels:
        for seed in range(5):
            for g in m.sample(label, seed):
                assert {n.category for n in g.nodes} <= seen[label]


def test_fixed_nodes_and_edges_of_the_initial_graph_stay():
    m = model()
    init = G.build([("t", "table", True), ("c", "customer"), ("ch", "chair", True)],
                   [("c", "ch", "sit on", True)])
    for seed in range(10):
        for g in m.sample("serve food", seed, init=init, max_keyframes=8):
            assert g.node("t").fixed and g.node("ch").fixed
            assert "c" in g and g.has("c", "ch", "sit on")  # c has a fixed edge: it cannot be deleted


def test_fitting_is_deterministic_for_a_seed():
    train = [s for s in data() if s.split == "train"]
    a, b = MarkovEditModel.fit(train, seed=1), MarkovEditModel.fit(train, seed=1)
    s = train[0]
    assert a.transition_nll(s.snippet.keyframes, s.snippet.label, 0) == \
        b.transition_nll(s.snippet.keyframes, s.snippet.label, 0)
    assert np.all([x == y for x, y in zip(a.sample("serve food", 3), b.sample("serve food", 3), strict=True)])
