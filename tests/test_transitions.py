"""Transition orders (section 5.4): random valid orders from G_k always reach G_{k+1}."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from generator.transitions import (
    AddEdge,
    AddNode,
    DeleteEdge,
    DeleteNode,
    apply,
    decision_sequence,
    sequence_transitions,
    transition,
)
from snippet.model import KeyframeDescription

MODULES = (DeleteNode, DeleteEdge, AddNode, AddEdge)  # section 5.2's order

IDS = ["a", "b", "c", "d", "e", "f"]
CATEGORIES = ["chef", "pot", "onion"]
INTERACTIONS = ["hold", "look at", "inside"]
STATUSES = ["walking", "cooking"]


@st.composite
def keyframes(draw):
    ids = draw(st.lists(st.sampled_from(IDS), unique=True, max_size=len(IDS)))
    nodes = [(i, draw(st.sampled_from(CATEGORIES))) for i in ids]
    edges = []
    if ids:
        pairs = st.tuples(st.sampled_from(ids), st.sampled_from(ids))
        for source, target in draw(st.lists(pairs, max_size=10)):
            category = draw(st.sampled_from(STATUSES if source == target else INTERACTIONS))
            edges.append((source, target, category))
    return KeyframeDescription.build(nodes, edges)


def edge_set(g):
    return {(e.source, e.target, c) for e in g.edges for c in e.categories}


@settings(max_examples=300, deadline=None)
@given(keyframes(), keyframes(), st.integers(0, 2**32 - 1))
def test_random_orders_reach_the_next_keyframe(g_k, g_next, seed):
    decisions = decision_sequence(g_k, g_next, rng=seed)
    reached = apply(g_k, decisions)  # raises if any decision is impossible when it comes
    assert reached.structure() == g_next.structure()
    # the modules come in section 5.2's order
    modules = [MODULES.index(type(d)) for d in decisions]
    assert modules == sorted(modules)
    # one decision per change, none twice
    assert len(set(decisions)) == len(decisions) == transition(g_k, g_next).size


@settings(max_examples=200, deadline=None)
@given(keyframes(), keyframes())
def test_the_four_sets(g_k, g_next):
    t = transition(g_k, g_next)
    before = {n.id: n.category for n in g_k.nodes}
    after = {n.id: n.category for n in g_next.nodes}
    kept = {i for i in before if after.get(i) == before[i]}
    assert set(t.deleted_nodes) == set(before) - kept
    assert {i for i, _ in t.added_nodes} == set(after) - kept
    # deleted edges are only those between nodes that both stay; edges at deleted nodes go with them
    assert all(s in kept and v in kept for s, v, _ in t.deleted_edges)
    assert set(t.deleted_edges) == {e for e in edge_set(g_k) - edge_set(g_next) if e[0] in kept and e[1] in kept}
    assert set(t.added_edges) <= edge_set(g_next) and not set(t.added_edges) & {
        e for e in edge_set(g_k) if e[0] in kept and e[1] in kept}
    assert transition(g_k, g_k).size == 0


def test_orders_are_random_and_seeded():
    g_k = KeyframeDescription.build([("a", "chef")])
    g_next = KeyframeDescription.build([("a", "chef"), *((i, "onion") for i in "bcdef")],
                                       [("a", i, "hold") for i in "bcdef"])
    orders = {tuple(decision_sequence(g_k, g_next, rng=seed)) for seed in range(20)}
    assert len(orders) > 10
    assert decision_sequence(g_k, g_next, rng=7) == decision_sequence(g_k, g_next, rng=7)


def test_a_changed_category_is_a_new_node_and_its_edges_go_with_it():
    g_k = KeyframeDescription.build([("a", "chef"), ("x", "onion")], [("a", "x", "hold"), ("x", "x", "walking")])
    g_next = KeyframeDescription.build([("a", "chef"), ("x", "pot")], [("a", "x", "look at")])
    t = transition(g_k, g_next)
    assert t.deleted_nodes == ("x",) and t.deleted_edges == ()
    assert t.added_nodes == (("x", "pot"),) and t.added_edges == (("a", "x", "look at"),)


def test_apply_refuses_impossible_decisions_and_keeps_fixed_flags():
    g = KeyframeDescription.build([("a", "chef", True), ("b", "pot")], [("a", "b", "look at", True)])
    with pytest.raises(ValueError, match="decision 0: no node 'z'"):
        apply(g, [DeleteNode("z")])
    with pytest.raises(ValueError, match="decision 1: edge a -> c names a missing node 'c'"):
        apply(g, [AddNode("d", "pot"), AddEdge("a", "c", "hold")])
    with pytest.raises(ValueError, match="already exists"):
        apply(g, [AddEdge("a", "b", "look at")])
    with pytest.raises(ValueError, match="no edge a -> b 'hold'"):
        apply(g, [DeleteEdge("a", "b", "hold")])
    kept = apply(g, [AddEdge("a", "b", "hold")])
    assert kept.node("a").fixed and kept.edge("a", "b").fixed and kept.edge("a", "b").categories == {"hold", "look at"}
    readded = apply(g, [DeleteNode("b"), AddNode("b", "pot"), AddEdge("a", "b", "hold")])
    assert not readded.edge("a", "b").fixed  # the edge of a new node is a new edge


def test_sequence_transitions_from_the_empty_graph():
    g1 = KeyframeDescription.build([("a", "chef")], [("a", "a", "walking")])
    g2 = KeyframeDescription.build([("a", "chef")], [("a", "a", "cooking")])
    first, second = sequence_transitions([g1, g2], from_empty=True)
    assert first.added_nodes == (("a", "chef"),) and first.added_edges == (("a", "a", "walking"),)
    assert second.deleted_edges == (("a", "a", "walking"),) and second.added_edges == (("a", "a", "cooking"),)
    assert len(sequence_transitions([g1, g2])) == 1 and sequence_transitions([g1]) == []
