"""Metrics over keyframe sequences: edit distance against the exact one, pruning against brute force, structure
identity up to renaming, every validity reason, causality with the spec's sources, the label classifier."""

import math
from functools import cache
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dsl.errors import SpecError
from dsl.spec import load_spec, parse_spec
from generator.data.synthetic import simulate
from generator.metrics import (
    EditDistance,
    LabelClassifier,
    StructureIndex,
    attachments,
    causality,
    keyframe_problems,
    mean_closest_distance,
    novelty,
    validity,
)
from snippet.model import KeyframeDescription as G

SPECS = Path(__file__).resolve().parent.parent / "specs"


@cache
def spec(stem: str):
    return load_spec(SPECS / f"{stem}.yaml")


@cache
def restaurant():
    return simulate("restaurant", 20, seed=3)


def rename(g: G, names: dict) -> G:
    return G.build([(names[n.id], n.category) for n in g.nodes],
                   [(names[e.source], names[e.target], set(e.categories)) for e in g.edges])


@st.composite
def small_graphs(draw, max_nodes=4):
    n = draw(st.integers(0, max_nodes))
    nodes = [(f"n{i}", draw(st.sampled_from(["chef", "pot", "onion"]))) for i in range(n)]
    edges = []
    if n:
        for s, t in draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=5)):
            pool = ["walking", "cooking"] if s == t else ["hold", "look at"]
            edges.append((f"n{s}", f"n{t}", draw(st.sets(st.sampled_from(pool), min_size=1))))
    return G.build(nodes, edges)


def exact_ged(a: G, b: G) -> float:
    def graph(g):
        out = nx.DiGraph()
        for node in g.nodes:
            out.add_node(node.id, category=node.category)
        for e in g.edges:
            out.add_edge(e.source, e.target, categories=e.categories)
        return out

    return nx.graph_edit_distance(
        graph(a), graph(b), node_subst_cost=lambda x, y: float(x["category"] != y["category"]),
        node_del_cost=lambda x: 1.0, node_ins_cost=lambda x: 1.0,
        edge_subst_cost=lambda x, y: float(x["categories"] != y["categories"]),
        edge_del_cost=lambda x: 1.0, edge_ins_cost=lambda x: 1.0)


# -- graph edit distance ---------------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(small_graphs(), small_graphs())
def test_edit_distance_is_an_edit_path_no_shorter_than_the_exact_distance(a, b):
    distances = EditDistance()
    approximate = distances.keyframes(a, b)
    assert exact_ged(a, b) <= approximate + 1e-9
    assert approximate <= len(a.nodes) + len(a.edges) + len(b.nodes) + len(b.edges)
    assert distances.lower_bound(distances.prepare(a), distances.prepare(b)) <= approximate


@settings(max_examples=40, deadline=None)
@given(small_graphs(max_nodes=5), st.randoms(use_true_random=False))
def test_a_renamed_copy_is_at_distance_zero(g, random):
    ids = [n.id for n in g.nodes]
    shuffled = ids[:]
    random.shuffle(shuffled)
    copy = rename(g, {a: f"x{b}" for a, b in zip(ids, shuffled, strict=True)})
    assert EditDistance().keyframes(g, copy) == 0.0
    assert EditDistance().sequences([g, g], [copy, copy]) == 0.0


def test_symmetric_holders_are_matched_by_the_refinement_rounds():
    # local structure alone cannot tell the two chefs apart; the rounds map each chef to the one holding
    # the onion its image holds
    a = G.build([("c1", "chef"), ("c2", "chef"), ("o1", "onion"), ("o2", "onion")],
                [("c1", "o1", "hold"), ("c2", "o2", "hold")])
    b = rename(a, {"c1": "k2", "c2": "k1", "o1": "p1", "o2": "p2"})
    assert EditDistance().keyframes(a, b) == 0.0
    moved = G.build([("c1", "chef"), ("c2", "chef"), ("o1", "onion"), ("o2", "onion")],
                    [("c1", "o1", "hold"), ("c1", "o2", "hold")])
    assert EditDistance().keyframes(a, moved) == 2.0  # one hold deleted, one inserted


def test_sequence_distance_is_normalised_by_both_sizes():
    a = G.build([("c", "chef")], [("c", "c", "walking")])
    b = G.build([("c", "chef")], [("c", "c", "standing")])
    distances = EditDistance()
    assert distances.sequences([a, a], [a, b]) == pytest.approx(1 / 8)  # one relabelled status over 2+2+2+2
    assert distances.sequences([a], [G(())]) == 1.0
    assert distances.sequences([G(())], [G(())]) == 0.0
    with pytest.raises(ValueError, match="different lengths"):
        distances.sequences([a], [a, a])


def test_closest_training_distance_equals_the_brute_force_minimum():
    sequences = restaurant()
    train = [s.snippet.keyframes for s in sequences if s.split == "train"]
    other = [s.snippet.keyframes for s in sequences if s.split != "train"]
    compared = 0
    for frames in other:
        same = [t for t in train if len(t) == len(frames)]
        if not same:
            continue
        brute = min(EditDistance().sequences(frames, t) for t in same)
        distance, length = EditDistance().closest(frames, train)
        assert length == len(frames)
        assert distance == pytest.approx(brute)
        assert 0.0 <= distance <= 1.0
        compared += 1
    assert compared >= 3


def test_closest_length_is_used_and_truncated_when_no_training_sequence_has_the_length():
    a, b = G.build([("w", "waiter")]), G.build([("t", "table")])
    distances = EditDistance()
    assert distances.closest([a, b, b, b], [[a, b], [b]]) == (0.0, 2)
    # lengths 1 and 3 are equally close to 2: both are candidates
    assert distances.closest([b, a], [[b], [a, a, a]]) == (0.0, 1)
    assert math.isnan(distances.closest([a], [])[0])
    report = mean_closest_distance([[a], [a, b, b]], [[a], [a, b]])
    assert report.distances == (0.0, 0.0) and report.other_length == 1


# -- novelty and uniqueness ------------------------------------------------------------------------------


def test_structure_identity_is_up_to_renaming_and_keeps_instances_apart():
    sequences = restaurant()
    train = [s.snippet.keyframes for s in sequences if s.split == "train"]
    frames = train[0]
    ids = sorted({n.id for g in frames for n in g.nodes})
    names = {node_id: f"renamed-{i}" for i, node_id in enumerate(reversed(ids))}
    copy = [rename(g, names) for g in frames]
    assert copy in StructureIndex([frames])
    assert novelty([copy], train) == 0.0
    assert StructureIndex([frames, copy, train[1]]).classes == 2
    # the same keyframes one by one, but the second chef is another instance: not the same sequence
    one = [G.build([("a", "chef")]), G.build([("a", "chef")])]
    two = [G.build([("a", "chef")]), G.build([("b", "chef")])]
    assert two not in StructureIndex([one])
    assert novelty([two], [one]) == 1.0
    assert math.isnan(novelty([], [one]))


# -- validity ---------------------------------------------------------------------------------------------

TINY = """\
format: activity-snippets/spec
version: 1
venue: tiny
nodes:
  person: {kind: character}
  seat: {kind: furniture, roles: [seating], footprint: {box: [0.5, 0.5]}, seat: {height: 0.45}}
  cup: {kind: item, footprint: {circle: 0.05}}
  crate: {kind: furniture, footprint: {box: [0.5, 0.5]}, produces: [cup]}
edges:
  look at: {reverse: looked at by}
  sit on:
    reverse: sat on by
    when: u is character and v is seating
    templates: [{kind: attachment, parent: v, anchor: seat}]
  hold:
    reverse: held by
    when: u is character and v is item
    templates: [{kind: attachment, parent: u, anchor: hand}]
  carry:
    reverse: carried by
    when: u is item and v is item
    templates: [{kind: attachment, parent: u, anchor: position}]
  sitting: {self: true, when: u is character}
"""


def test_every_validity_reason():
    tiny = parse_spec(TINY, "tiny.yaml")
    cases = [
        (G.build([("a", "dragon")]), "unknown node category 'dragon'"),
        (G.build([("a", "person")], [("a", "a", "dancing")]), "unknown edge category 'dancing'"),
        (G.build([("a", "person"), ("b", "person")], [("a", "b", "sitting")]),
         "status 'sitting' on an edge between two nodes"),
        (G.build([("a", "person")], [("a", "a", "look at")]), "interaction 'look at' on a self edge"),
        (G.build([("c", "cup")], [("c", "c", "sitting")]), "status 'sitting' not for 'cup'"),
        (G.build([("c", "cup"), ("a", "person")], [("c", "a", "hold")]), "'hold' not allowed from 'cup' to 'person'"),
        (G.build([("a", "person"), ("b", "person"), ("c", "cup")], [("a", "c", "hold"), ("b", "c", "hold")]),
         "'cup' held by two characters"),
        (G.build([("a", "person"), ("s", "seat"), ("t", "seat")], [("a", "s", "sit on"), ("a", "t", "sit on")]),
         "'person' attached to two parents"),
        (G.build([("c", "cup"), ("d", "cup")], [("c", "d", "carry"), ("d", "c", "carry")]),
         "attachment cycle through 'cup'"),
    ]
    for g, reason in cases:
        assert reason in keyframe_problems(tiny, [g], 0), reason
    fine = G.build([("a", "person"), ("s", "seat"), ("c", "cup")],
                   [("a", "s", "sit on"), ("a", "c", "hold"), ("a", "a", "sitting"), ("a", "c", "look at")])
    assert keyframe_problems(tiny, [fine], 0) == []
    changed = [G.build([("x", "person")]), G.build([("x", "cup")])]
    assert keyframe_problems(tiny, changed, 1) == ["a node changes category from 'person' to 'cup'"]
    report = validity(tiny, [[fine, fine], [fine, cases[0][0]]])
    assert (report.keyframes, report.valid_keyframes, report.sequences, report.valid_sequences) == (4, 3, 2, 1)
    assert report.reasons == {"unknown node category 'dragon'": 1}


def test_simulated_sequences_are_valid_in_their_specs():
    for stem, venue in (("restaurant", "restaurant"), ("barber", "barber shop")):
        sequences = simulate(venue, 4, seed=1)
        report = validity(spec(stem), [s.snippet.keyframes for s in sequences])
        assert report.keyframe_rate == 1.0 and report.sequence_rate == 1.0, report.reasons


def test_attachments_follow_the_template_conditions():
    # inside: a pot is the parent of what is in it, a dish of the soup in it (two templates, two conditions)
    g = G.build([("p", "pot"), ("o", "onion"), ("d", "dish"), ("s", "soup")], [("o", "p", "inside"),
                                                                               ("s", "d", "inside")])
    links = attachments(spec("kitchen"), [g], 0)
    assert [(a.child, a.parent, a.edge) for a in links] == [("o", "p", "inside"), ("s", "d", "inside")]


# -- causality -------------------------------------------------------------------------------------------


def test_causality_counts_items_added_without_a_carrier_or_a_source():
    kitchen = spec("kitchen")
    start = G.build([("c", "chef"), ("p", "pot"), ("od", "onion dispenser"), ("k", "counter"),
                     ("old", "onion")], [("old", "k", "above")])  # the initial scene's onion needs no cause
    later = G.build([("c", "chef"), ("p", "pot"), ("od", "onion dispenser"), ("k", "counter"), ("old", "onion"),
                     ("held", "onion"), ("fresh", "onion"), ("soup", "soup"), ("dish", "dish"), ("stray", "dish"),
                     ("plated", "soup")],
                    [("c", "held", "hold"), ("fresh", "od", "above"),  # at its dispenser (the edge's way is free)
                     ("soup", "p", "inside"), ("c", "dish", "hold"), ("plated", "dish", "inside"),  # carried in a dish
                     ("stray", "k", "above")])
    report = causality(kitchen, [[start, later]])
    assert (report.added, report.uncaused) == (6, 1)
    assert report.categories == {"dish": 1}
    assert report.rate == pytest.approx(1 / 6)
    # no movable item added: no rate
    assert math.isnan(causality(kitchen, [[start, start]]).rate)


def test_the_sources_come_from_the_spec():
    sequences = [s.snippet.keyframes for s in simulate("reception", 20, seed=0)]
    reception = spec("reception")
    assert causality(reception, sequences).uncaused == 0
    # the documents the simulator lays on the desk have no cause once the desk produces nothing
    text = (SPECS / "reception.yaml").read_text(encoding="utf-8")
    assert "produces: [documents]" in text
    bare = parse_spec(text.replace("produces: [documents]", ""), "reception.yaml")
    report = causality(bare, sequences)
    assert report.uncaused > 0 and set(report.categories) == {"documents"}


def test_produces_names_known_categories():
    kitchen = spec("kitchen")
    assert kitchen.categories["onion dispenser"].produces == {"onion"}
    assert kitchen.categories["pot"].produces == {"soup"}
    with pytest.raises(SpecError) as error:
        parse_spec(TINY.replace("produces: [cup]", "produces: [mug]"), "tiny.yaml")
    assert str(error.value).startswith("tiny.yaml:8:69: ")  # the name inside the list
    assert "nodes.crate.produces[0]: unknown node category 'mug'" in str(error.value)
    with pytest.raises(SpecError, match="produces: expected an array"):
        parse_spec(TINY.replace("produces: [cup]", "produces: cup"), "tiny.yaml")


# -- label recognisability ----------------------------------------------------------------------------------


def test_the_label_classifier_recognises_held_out_sequences():
    sequences = restaurant()
    train = [s for s in sequences if s.split == "train"]
    held_out = [s for s in sequences if s.split != "train"]
    classifier = LabelClassifier.fit([s.snippet.keyframes for s in train], [s.snippet.label for s in train])
    assert classifier.labels == ("serve food", "serve wine", "take orders")
    predicted = classifier.predict([s.snippet.keyframes for s in held_out])
    assert np.mean([p == s.snippet.label for p, s in zip(predicted, held_out, strict=True)]) >= 0.8
    again = LabelClassifier.fit([s.snippet.keyframes for s in train], [s.snippet.label for s in train])
    assert np.array_equal(again.weights, classifier.weights)
    single = LabelClassifier.fit([s.snippet.keyframes for s in train[:3]], ["x"] * 3)
    assert single.predict([held_out[0].snippet.keyframes]) == ["x"]
