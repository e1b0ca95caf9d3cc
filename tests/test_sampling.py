"""Sampling: valid graphs, determinism, budgets, partial graphs whose fixed parts are never touched."""

from __future__ import annotations

import pytest

from generator import sampling
from generator.dataset import read_dataset
from generator.errors import GenerationError
from generator.sampling import Sampler, generate
from generator.transitions import AddEdge, AddNode, transition
from snippet.model import Edge, KeyframeDescription, Node

LABEL = "serve food"


def test_same_seed_same_sequence_other_seed_other(tiny_model):
    a = generate(tiny_model.model, LABEL, rng=4)
    b = generate(tiny_model.model, LABEL, rng=4)
    assert a.keyframes == b.keyframes and a.log_probability == b.log_probability
    others = {tuple(g.structure() for g in generate(tiny_model.model, LABEL, rng=s).keyframes) for s in range(5)}
    assert len(others) > 1


@pytest.mark.parametrize("seed", range(6))
def test_samples_are_structurally_valid_and_in_the_support(tiny_model, seed):
    vocabulary = tiny_model.vocabulary
    result = generate(tiny_model.model, LABEL, rng=seed, max_keyframes=8)
    assert 1 <= len(result.keyframes) <= 8
    allowed_nodes = set(vocabulary.categories_of(LABEL))
    triples = set(vocabulary.triples_of(vocabulary.venue_of(LABEL)))
    for g in result.keyframes:
        for node in g.nodes:
            assert node.category in allowed_nodes
        for edge in g.edges:
            kinds = vocabulary.statuses if edge.is_self else vocabulary.interactions
            assert edge.categories <= set(kinds)
            for c in edge.categories:
                assert (g.node(edge.source).category, g.node(edge.target).category, c) in triples
    # the recorded decisions replay into the keyframes
    previous = KeyframeDescription(())
    for g, decisions in zip(result.keyframes, result.decisions, strict=True):
        assert transition(previous, g).size == len(decisions)
        previous = g


def test_max_keyframes_is_a_budget(tiny_model):
    for seed in range(5):
        result = generate(tiny_model.model, LABEL, rng=seed, max_keyframes=2)
        assert len(result.keyframes) <= 2
        assert result.stopped in ("terminated", "max keyframes")


class _NoEdgeStop:
    """The model, with the add-edges module's STOP never chosen: the module runs until its budget."""

    def __init__(self, model):
        self.model = model

    def __getattr__(self, name):
        return getattr(self.model, name)

    def add_edge_scores_of(self, query, table):
        scores = self.model.add_edge_scores_of(query, table).copy()
        scores[..., 0] = -1e4
        return scores


@pytest.mark.parametrize("customers", [2, 9])
def test_the_edge_modules_budget_grows_with_the_graph(tiny_model, monkeypatch, customers):
    """A large keyframe may need more new edges than MAX_STEPS (a sitter per chair): the add-edges module may take
    STEPS_PER_NODE decisions per node where that is more; a small graph keeps MAX_STEPS."""
    monkeypatch.setattr(sampling, "MAX_STEPS", 6)
    monkeypatch.setattr(sampling, "STEPS_PER_NODE", 1)
    init = KeyframeDescription((Node("t", "table"), *(Node(f"c{i}", "customer") for i in range(customers))))
    sampler = Sampler(tiny_model.model, LABEL, 0, restrict=False)  # OTHER open: candidates never run out
    sampler.model = _NoEdgeStop(sampler.model)
    result = sampler.sample(1, init=init)
    nodes = len(result.keyframes[0].nodes)
    added = [d for d in result.decisions[0] if isinstance(d, AddEdge)]
    assert len(added) == sampling.edge_budget(nodes) == max(6, nodes)
    assert (len(added) > 6) == (nodes > 6)


def test_a_partial_graph_is_completed_and_its_fixed_parts_survive_every_keyframe(tiny_model):
    vocabulary = tiny_model.vocabulary
    assert {"waitress", "table", "customer"} <= set(vocabulary.categories_of(LABEL))
    init = KeyframeDescription((Node("table-1", "table", fixed=True), Node("guest", "customer", fixed=True),
                                Node("w", "waitress")),
                               (Edge("guest", "table-1", frozenset({"on the side of"}), fixed=True),))
    for seed in range(4):
        result = generate(tiny_model.model, LABEL, rng=seed, init=init, max_keyframes=6)
        first = result.keyframes[0]
        assert {"table-1", "guest", "w"} <= {n.id for n in first.nodes}
        assert result.decisions[0][:3] == [AddNode("table-1", "table"), AddNode("guest", "customer"),
                                           AddNode("w", "waitress")]  # the partial graph: the first decisions
        for g in result.keyframes:
            assert "table-1" in g and "guest" in g and g.node("guest").fixed
            assert g.has("guest", "table-1", "on the side of") and g.edge("guest", "table-1").fixed


def test_forced_decisions_start_the_next_transition(tiny_model, tiny_dataset):
    """Section 7.3: a player's change is the next transition's first decision; the model completes the rest."""
    vocabulary = tiny_model.vocabulary
    real = next(s.snippet for s in read_dataset(tiny_dataset) if s.snippet.label == LABEL)
    history = real.keyframes[:2]
    last = history[-1]
    support = set(vocabulary.triples_of(vocabulary.venue_of(LABEL)))
    forced = next(AddEdge(u.id, v.id, c) for u in last.nodes for v in last.nodes if u.id != v.id
                  for c in vocabulary.interactions
                  if (u.category, v.category, c) in support and not last.has(u.id, v.id, c))
    for seed in range(3):
        result = Sampler(tiny_model.model, LABEL, seed).sample(1, history=history, forced=[forced])
        assert len(result.keyframes) == 1
        assert result.keyframes[0].has(forced.source, forced.target, forced.category)
        assert forced in result.decisions[0]


def test_unknown_label_lists_the_known_ones(tiny_model):
    with pytest.raises(GenerationError, match="unknown activity label 'dance'.*'serve food'"):
        Sampler(tiny_model.model, "dance")


@pytest.mark.parametrize("init, message", [
    (KeyframeDescription((Node("x", "unicorn"),)), "category 'unicorn', which this model does not know"),
    (KeyframeDescription((Node("x", "customer"),), (Edge("x", "x", frozenset({"look at"})),)),
     "'look at', which is not a known status"),
])
def test_a_partial_graph_with_unknown_categories_is_reported(tiny_model, init, message):
    with pytest.raises(GenerationError, match=message):
        generate(tiny_model.model, LABEL, rng=0, init=init)


def test_a_fixed_node_the_label_cannot_use_is_reported(tiny_model):
    vocabulary = tiny_model.vocabulary
    foreign = sorted(set(vocabulary.node_categories) - set(vocabulary.categories_of(LABEL)))
    if not foreign:
        pytest.skip("every category of the tiny dataset occurs with the label")
    init = KeyframeDescription((Node("x", foreign[0], fixed=True),))
    with pytest.raises(GenerationError, match=f"fixed node 'x' \\('{foreign[0]}'\\) never takes part"):
        generate(tiny_model.model, LABEL, rng=0, init=init)


def test_temperature_must_be_positive(tiny_model):
    with pytest.raises(GenerationError, match="temperature must be positive"):
        Sampler(tiny_model.model, LABEL, temperature=0)


def test_the_signatures_kept_up_to_date_are_those_made_again(tiny_model):
    """The add-edges module keeps every node's signatures and interaction targets up to date edge by edge; they are
    the sets made again from the graph (so the signature rule sees the same)."""
    graph = sampling._Graph({"w": "waitress", "t": "table", "c": "customer"}, {("c", "t"): {"on the side of"}})
    present, targets = sampling.Sampler._all_signatures(graph), sampling.Sampler._out_targets(graph)
    for triple in [("w", "w", "standing"), ("w", "t", "look at"), ("c", "w", "look at"), ("w", "c", "look at"),
                   ("w", "t", "on the side of")]:
        graph.edges.setdefault(triple[:2], set()).add(triple[2])
        sampling.Sampler._add_signature(triple, present, targets)
        assert present == sampling.Sampler._all_signatures(graph)
        assert targets == sampling.Sampler._out_targets(graph)
    assert targets["w"]["look at"] == {"t", "c"} and ("self", "standing") in present["w"]
