"""The venue spec's rules as masks of the generator: compiled from the spec, the same in training and sampling."""

from __future__ import annotations

import dataclasses

import pytest
import torch

import generator.sampling as sampling
from dsl.spec import load_spec
from generator.dataset import read_dataset
from generator.encoding import encode, transition_nll
from generator.metrics import causality, validity
from generator.model import GraphGenerator, ModelConfig
from generator.rules import DeleteState, RuleState, SpecRules, entry_barred, foreign_barred, rules_for
from generator.transitions import AddEdge, AddNode, DeleteEdge, DeleteNode
from generator.vocabulary import GeneratorVocabulary
from snippet.model import KeyframeDescription
from tests.short_samples import short_samples

KITCHEN = load_spec("specs/kitchen.yaml")
RESTAURANT = load_spec("specs/restaurant.yaml")


@pytest.fixture(scope="module")
def setup(tiny_dataset):
    sequences = read_dataset(tiny_dataset)
    vocabulary = GeneratorVocabulary.from_sequences(sequences)
    rules = rules_for(sequences, vocabulary)
    torch.manual_seed(0)
    model = GraphGenerator(vocabulary, ModelConfig(hidden=16, rounds=2), rules).eval()
    torch.manual_seed(0)
    plain = GraphGenerator(vocabulary, ModelConfig(hidden=16, rounds=2)).eval()
    pairs = [(s.snippet.keyframes, s.snippet.label) for s in sequences]
    return vocabulary, model, plain, pairs


def kitchen_rules() -> SpecRules:
    vocabulary = GeneratorVocabulary(("chef", "onion", "pot", "onion dispenser", "dish", "soup"),
                                     ("hold", "inside", "above", "look at"), ("standing", "cooking"),
                                     ("cook onion soup",), ("kitchen",), (("chef", "onion"),), (("kitchen", ()),))
    return SpecRules.from_spec(KITCHEN, vocabulary)


def test_compiled_rules_say_what_the_kitchen_spec_says():
    rules = kitchen_rules()
    assert ("chef", "onion", "hold") in rules.allowed and ("onion", "chef", "hold") not in rules.allowed
    assert ("pot", "pot", "cooking") in rules.allowed and ("chef", "pot", "inside") not in rules.allowed
    assert rules.links_of({"c": "chef", "o": "onion"}, ("c", "o", "hold")) == (("o", "c", "hand"),)
    assert "onion" in rules.produces["onion dispenser"] and "chef" in rules.characters
    assert SpecRules.from_dict(rules.to_dict()) == rules


def test_an_attached_item_takes_no_second_parent_and_a_hand_no_third_item():
    rules = kitchen_rules()
    nodes = {"c": "chef", "d": "chef", "o": "onion", "p": "pot", "x": "onion", "y": "onion"}
    state = RuleState(rules, nodes, {("c", "o"): {"hold"}})
    assert state.barred(("d", "o", "hold")) and state.barred(("o", "p", "inside"))
    assert not state.barred(("c", "o", "look at")) and not state.barred(("c", "x", "hold"))
    assert state.barred(("o", "c", "hold"))  # the spec allows no item to hold a chef
    state.add(("c", "x", "hold"))
    assert state.barred(("c", "y", "hold"))  # at most two items in hand


def test_stop_waits_for_an_item_to_have_a_cause():
    rules = kitchen_rules()
    nodes = {"c": "chef", "o": "onion", "k": "onion dispenser"}
    state = RuleState(rules, nodes, {}, arrived=["o"])
    candidates = [("c", "o", "hold"), ("c", "k", "look at")]
    assert state.must_continue(candidates, state.barred_mask(candidates))
    assert not state.must_continue(candidates, [True, False])  # nothing left that would give it one
    state.add(("c", "o", "hold"))
    assert state.caused("o") and not state.must_continue(candidates, state.barred_mask(candidates))
    # the first keyframe sets the scene: nothing in it needs a cause
    assert not RuleState(rules, nodes, {}).must_continue(candidates, [False, False])


def test_sampler_and_teacher_forcing_agree_under_the_rules(setup, monkeypatch):
    """With the rules the model is one distribution in both code paths: the sampler's log-probability of what it
    drew equals minus the teacher-forced NLL of the same decisions, with the same masks."""
    vocabulary, model, _, pairs = setup
    checked = 0
    for result in short_samples(model, pairs[0][1], monkeypatch):
        with torch.no_grad():
            batch = encode(vocabulary, [(result.keyframes, pairs[0][1])], orders=[result.decisions],
                           rules=model.rules)
            nll = transition_nll(model, batch)
        assert batch.ae_barred is not None and batch.exempted == 0
        assert result.log_probability == pytest.approx(-float(nll.sum()), rel=1e-4, abs=1e-3)
        checked += 1
    assert checked >= 3


def test_an_untrained_model_under_the_rules_breaks_none_of_them(setup):
    """Even random weights sample valid keyframes when the spec's rules are part of the model; the same weights
    without them do not."""
    vocabulary, model, plain, pairs = setup
    label = pairs[0][1]
    with_rules = [sampling.generate(model, label, rng=seed, max_keyframes=6, restrict=False).keyframes
                  for seed in range(8)]
    without = [sampling.generate(plain, label, rng=seed, max_keyframes=6, restrict=False).keyframes
               for seed in range(8)]
    ruled, free = validity(RESTAURANT, with_rules), validity(RESTAURANT, without)
    assert ruled.keyframe_rate > free.keyframe_rate
    assert not any("two parents" in r or "two characters" in r or "not allowed" in r for r in ruled.reasons)
    assert causality(RESTAURANT, with_rules).uncaused <= causality(RESTAURANT, without).uncaused


def test_training_data_is_scored_under_the_rules_with_finite_nll(setup):
    vocabulary, model, plain, pairs = setup
    batch = encode(vocabulary, pairs[:4], rng=0, rules=model.rules)
    assert batch.ae_barred is not None and batch.ae_barred.any()
    with torch.no_grad():
        ruled = transition_nll(model, batch)
        free = transition_nll(model, encode(vocabulary, pairs[:4], rng=0))
    assert torch.isfinite(ruled).all()
    # a normalisation over fewer choices: the same weights give the data at least the probability
    assert float(ruled.sum()) < float(free.sum())
    assert KeyframeDescription(()) is not None


def test_an_item_enters_only_where_it_can_have_a_cause():
    rules = kitchen_rules()
    categories = ("chef", "onion", "dish", "pot")
    full = {"c": "chef", "a": "onion", "b": "onion"}
    hands_full = {("c", "a"): {"hold"}, ("c", "b"): {"hold"}}
    # both hands hold something and nothing here makes an onion or a dish: neither may enter; a chef or a pot may
    assert list(entry_barred(rules, categories, full, hands_full, [])) == [False, True, True, False]
    # an onion dispenser makes onions: an onion may enter at it
    at_source = {**full, "k": "onion dispenser"}
    assert list(entry_barred(rules, categories, at_source, hands_full, [])) == [False, False, True, False]
    # one hand free: one item may enter, not a second one that would need it too
    one_free = {("c", "a"): {"hold"}}
    assert not entry_barred(rules, categories, full, one_free, [])[2]
    assert entry_barred(rules, categories, {**full, "d": "dish"}, one_free, ["d"])[1]


def test_a_source_counts_only_where_the_model_has_an_edge_to_it():
    """An onion dispenser makes onions, but where no candidate edge joins an onion to it (the training support),
    the model could never give the onion that cause: with the hands full it may not enter."""
    rules = kitchen_rules()
    nodes = {"c": "chef", "a": "onion", "b": "onion", "k": "onion dispenser"}
    hands_full = {("c", "a"): {"hold"}, ("c", "b"): {"hold"}}
    support = {("chef", "onion"): ("hold",), ("chef", "onion dispenser"): ("look at",)}
    assert not entry_barred(rules, ("onion",), nodes, hands_full, [])[0]
    assert entry_barred(rules, ("onion",), nodes, hands_full, [], support)[0]
    assert not entry_barred(rules, ("onion",), nodes, hands_full, [], {**support, ("onion", "onion dispenser"):
                                                                       ("above",)})[0]
    old = SpecRules.from_dict({k: v for k, v in rules.to_dict().items() if k != "entry_supported"})
    assert not old.entry_supported and not entry_barred(old, ("onion",), nodes, hands_full, [], support)[0]


def test_a_hand_stays_free_for_an_item_that_entered_without_a_cause():
    """A chef with one free hand and a new onion to carry does not spend that hand on another item first."""
    rules = kitchen_rules()
    nodes = {"c": "chef", "old": "onion", "held": "onion", "new": "onion"}
    state = RuleState(rules, nodes, {("c", "held"): {"hold"}}, arrived=["new"])
    assert state.barred(("c", "old", "hold")) and not state.barred(("c", "new", "hold"))
    old = SpecRules.from_dict({k: v for k, v in rules.to_dict().items() if k != "reserve_hands"})
    assert not RuleState(old, nodes, {("c", "held"): {"hold"}}, arrived=["new"]).barred(("c", "old", "hold"))


def restaurant_rules() -> SpecRules:
    vocabulary = GeneratorVocabulary(("customer", "chair", "table", "onion"), ("sit on", "look at"),
                                     ("sitting", "standing", "walking"), ("serve food",), ("restaurant",),
                                     (("customer", "chair", "table"),), (("restaurant", ()),))
    return SpecRules.from_spec(RESTAURANT, vocabulary)


def test_a_category_of_another_venue_never_enters():
    """The restaurant's rules know its own categories only: an onion (the kitchen's) is barred from the add-nodes
    module; a checkpoint's rules of before the field bar nothing."""
    rules = restaurant_rules()
    assert list(foreign_barred(rules, ("customer", "onion", "chair"))) == [False, True, False]
    assert SpecRules.from_dict(rules.to_dict()) == rules
    old = SpecRules.from_dict({k: v for k, v in rules.to_dict().items() if k != "known"})
    assert old.known is None and not foreign_barred(old, ("onion",)).any()


def test_the_sampler_adds_no_category_the_spec_lacks(setup):
    """With the restaurant's spec narrowed to leave out plates, no sampled keyframe has one, in the first keyframe
    or later; with the spec as it is, the same seeds add plates (so the check could fail)."""
    vocabulary, model, _, pairs = setup
    label, venue = pairs[0][1], vocabulary.venue_of(pairs[0][1])
    rules = model.rules[venue]
    assert "plate" in rules.known

    def plates(m):
        return sum(n.category == "plate" for seed in range(6) for g in sampling.generate(
            m, label, rng=seed, max_keyframes=4, restrict=False).keyframes for n in g.nodes)

    assert plates(model) > 0
    narrowed = GraphGenerator(vocabulary, model.config, {venue: dataclasses.replace(rules, known=rules.known - {
        "plate"})}).eval()
    narrowed.load_state_dict(model.state_dict())
    assert plates(narrowed) == 0


def test_a_sitter_that_lost_its_seat_may_not_stop_deleting_until_it_stands():
    rules = restaurant_rules()
    nodes = {"c": "customer", "k": "chair"}
    edges = {("c", "k"): {"sit on"}, ("c", "c"): {"sitting"}}
    candidates = [("c", "c", "sitting"), ("c", "k", "sit on")]
    state = DeleteState(rules, nodes, edges)
    assert not state.must_continue(candidates, [False, False])  # seated: STOP is free
    state.remove(("c", "k", "sit on"))
    assert state.short() == [("c", "sitting")]
    assert state.must_continue(candidates, [False, True])  # sitting on nothing: it must go
    assert not state.must_continue(candidates, [True, True])  # nothing left that would mend it
    state.remove(("c", "c", "sitting"))
    assert not state.must_continue(candidates, [True, True])
    # the seat deleted in the delete-nodes module: the same
    assert DeleteState(rules, {"c": "customer"}, {("c", "c"): {"sitting"}}).must_continue(candidates[:1], [False])
    old = SpecRules.from_dict({k: v for k, v in rules.to_dict().items() if k != "lower_bounds"})
    assert not DeleteState(old, {"c": "customer"}, {("c", "c"): {"sitting"}}).must_continue(candidates[:1], [False])


def test_sitting_is_not_added_where_no_seat_is_free():
    rules = restaurant_rules()
    nodes = {"a": "customer", "b": "customer", "k": "chair"}
    candidates = [("a", "a", "sitting"), ("a", "k", "sit on"), ("b", "b", "sitting"), ("b", "k", "sit on")]
    state = RuleState(rules, nodes, {})
    assert not state.barred_mask(candidates).any()  # one free chair: either may sit
    state.add(("a", "k", "sit on"))
    assert list(state.barred_mask(candidates)) == [False, False, True, True]  # b has no seat left to sit on



def test_a_status_just_added_keeps_its_bounds_when_the_mask_is_recomputed():
    """Recomputing the mask of the status just added (a candidate like any other) leaves the node walking: a
    walker takes no seat (it once did, the status dropped while its own mask was checked)."""
    rules = restaurant_rules()
    candidates = [("b", "b", "walking"), ("b", "k", "sit on")]
    state = RuleState(rules, {"b": "customer", "k": "chair"}, {})
    assert not state.barred_mask(candidates).any()
    state.add(("b", "b", "walking"))
    assert state.barred_mask(candidates)[1] and state.barred(("b", "k", "sit on"))


def test_a_barred_delete_stop_has_probability_zero_and_the_data_stays_finite(setup):
    """A sitter whose seat goes (its chair deleted) stops sitting in the same transition: the sampler never
    leaves it sitting on nothing, and teacher forcing scores the transition that stands it up with a finite NLL,
    the STOP before the status went barred."""
    vocabulary, model, _, pairs = setup
    label = pairs[0][1]
    seated = KeyframeDescription.build([("c", "customer"), ("k", "chair"), ("t", "table")],
                                       [("c", "k", "sit on"), ("c", "c", "sitting"), ("c", "t", "look at")])
    for seed in range(12):
        result = sampling.Sampler(model, label, seed, restrict=False).sample(
            1, history=[seated], forced=[DeleteNode("k")], terminate=False)
        after = result.keyframes[0]
        assert not any(e.is_self and "sitting" in e.categories for e in after.edges if e.source == "c")
    stood = KeyframeDescription.build([("c", "customer"), ("t", "table")], [("c", "t", "look at")])
    order = [[AddNode("c", "customer"), AddNode("k", "chair"), AddNode("t", "table"), AddEdge("c", "k", "sit on"),
              AddEdge("c", "c", "sitting"), AddEdge("c", "t", "look at")],
             [DeleteNode("k"), DeleteEdge("c", "c", "sitting")]]
    batch = encode(vocabulary, [([seated, stood], label)], orders=[order], rules=model.rules)
    assert batch.de_stop_barred is not None and batch.exempted == 0
    assert batch.de_stop_barred[1].tolist()[:2] == [True, False]  # before "sitting" went, then after
    with torch.no_grad():
        assert torch.isfinite(transition_nll(model, batch)).all()


def test_a_seat_is_kept_for_a_sitter_that_has_none():
    """A sitter without a seat and one free chair: nobody else takes the chair, and no third node starts sitting."""
    rules = restaurant_rules()
    nodes = {"a": "customer", "b": "customer", "c": "customer", "k": "chair"}
    candidates = [("a", "k", "sit on"), ("b", "k", "sit on"), ("c", "c", "sitting")]
    state = RuleState(rules, nodes, {("a", "a"): {"sitting"}})
    assert list(state.barred_mask(candidates)) == [False, True, True]
    state.add(("a", "k", "sit on"))
    assert list(state.barred_mask(candidates)) == [False, True, True]  # a sits; the chair has its sitter


def test_a_hand_counts_for_an_entry_only_where_the_model_can_put_the_item_in_it():
    """The spec lets a customer hold a plate, but where the candidates only let it look at one, a plate may not
    enter at a table of customers (nothing would carry it); with a candidate hold it may."""
    vocabulary = GeneratorVocabulary(("customer", "plate", "table"), ("hold", "look at"), ("sitting",),
                                     ("serve food",), ("restaurant",), (("customer", "plate", "table"),),
                                     (("restaurant", ()),))
    rules = SpecRules.from_spec(RESTAURANT, vocabulary)
    nodes = {"c": "customer", "t": "table"}
    looks = {("customer", "plate"): ("look at",)}
    assert rules.may_hold("customer", "plate")
    assert entry_barred(rules, ("plate",), nodes, {}, [], looks)[0]
    assert not entry_barred(rules, ("plate",), nodes, {}, [], {("customer", "plate"): ("hold", "look at")})[0]
    old = SpecRules.from_dict({k: v for k, v in rules.to_dict().items() if k != "entry_held"})
    assert not entry_barred(old, ("plate",), nodes, {}, [], looks)[0]


def test_a_sitter_without_a_seat_does_not_start_walking():
    rules = restaurant_rules()
    candidates = [("a", "a", "walking"), ("a", "k", "sit on"), ("b", "b", "walking")]
    state = RuleState(rules, {"a": "customer", "b": "customer", "k": "chair"}, {("a", "a"): {"sitting"}})
    assert list(state.barred_mask(candidates)) == [True, False, False]
    state.add(("a", "k", "sit on"))
    assert not state.barred_mask(candidates)[2]


def test_menus_stack_in_one_hand_without_taking_it():
    """The restaurant's hand bound does not count menus: a waiter with two menus takes a third (the data's take
    orders does, which the rules once barred), and a menu may enter at a waiter whose hands are full."""
    vocabulary = GeneratorVocabulary(("waiter", "menu", "plate"), ("hold",), ("walking",), ("take orders",),
                                     ("restaurant",), (("waiter", "menu", "plate"),), (("restaurant", ()),))
    rules = SpecRules.from_spec(RESTAURANT, vocabulary)
    assert rules.hand_exempt() == {"menu"}
    nodes = {"w": "waiter", "a": "menu", "b": "menu", "c": "menu", "p": "plate", "q": "plate"}
    state = RuleState(rules, nodes, {("w", "a"): {"hold"}, ("w", "b"): {"hold"}})
    assert not state.barred(("w", "c", "hold")) and not state.barred(("w", "p", "hold"))
    state.add(("w", "p", "hold"))
    state.add(("w", "q", "hold"))
    assert not state.barred(("w", "c", "hold"))  # two plates and two menus: a menu still goes on the stack
    full = {("w", "p"): {"hold"}, ("w", "q"): {"hold"}}
    support = {("waiter", "menu"): ("hold",), ("waiter", "plate"): ("hold",)}
    assert list(entry_barred(rules, ("menu", "plate"), {"w": "waiter", "p": "plate", "q": "plate"}, full, [],
                             support)) == [False, True]


def test_restricted_samples_hold_no_more_of_a_category_than_a_training_keyframe_of_the_label(setup):
    """The sampler's count rule (restricted sampling only): no keyframe holds more nodes of a category than one
    training keyframe of the label does (a serve food has one table). The untrained model goes over the bound
    once the rule is off, so the rule is what holds it."""
    from collections import Counter

    vocabulary, model, _, pairs = setup
    label = pairs[0][1]
    most = vocabulary.most_of(label)
    assert most and all(n >= 1 for n in most.values())

    def worst(bounded: bool) -> int:
        over = 0
        for seed in range(6):
            sampler = sampling.Sampler(model, label, seed, restrict=True)
            if not bounded:
                sampler.most = {}  # the rule off
            for frame in sampler.sample(6, terminate=False).keyframes:
                held = Counter(node.category for node in frame.nodes)
                over = max([over, *(held[c] - most.get(c, held[c]) for c in held)])
        return over

    assert worst(True) <= 0
    assert worst(False) > 0


def test_the_allowed_count_is_every_allowed_triple_over_the_nodes():
    """OTHER's pool size (the spec's allowed triples over a graph, per category pair counted once per rules object)
    equals counting the triples one by one, for every mix of categories and for the same rules asked again."""
    rules = restaurant_rules()
    statuses, interactions = ("sitting", "walking"), ("sit on", "look at", "talk to")
    for nodes in ({"a": "customer", "b": "customer", "k": "chair"}, {"a": "customer", "k": "chair", "j": "chair"},
                  {"a": "customer"}, {}):
        brute = sum((nodes[u], nodes[v], c) in rules.allowed for u in nodes for v in nodes
                    for c in (statuses if u == v else interactions))
        assert rules.allowed_count(nodes, statuses, interactions) == brute
        assert rules.allowed_count(nodes, set(statuses), list(interactions)) == brute  # the cache's key is the set
    assert rules.allowed_count({"a": "customer", "k": "chair"}, statuses, interactions) > 0


def test_the_shortfall_follows_links_and_statuses_but_not_other_edges():
    """The lower bounds' shortfall (a sitter without its seat) is kept between additions that cannot change it
    (a look), and made again after a link or a status; a cause tried on a copy leaves it as it was."""
    rules = restaurant_rules()
    nodes = {"a": "customer", "k": "chair", "b": "customer"}
    candidates = [("a", "k", "sit on"), ("a", "b", "look at")]
    state = RuleState(rules, nodes, {})
    assert state._short() == []
    state.add(("a", "a", "sitting"))
    assert [node for _, node in state._short()] == ["a"]
    assert state.must_continue(candidates, state.barred_mask(candidates))
    state.add(("a", "b", "look at"))
    assert [node for _, node in state._short()] == ["a"]
    state.add(("a", "k", "sit on"))
    assert state._short() == [] and not state.must_continue(candidates, state.barred_mask(candidates))
