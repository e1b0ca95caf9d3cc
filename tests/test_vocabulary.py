"""The generator's vocabulary and the structure it learns for restricted sampling."""

from __future__ import annotations

import pytest

from generator.dataset import Sequence, read_dataset
from generator.errors import DatasetError
from generator.sampling import generate
from generator.vocabulary import GeneratorVocabulary, signatures
from snippet.model import KeyframeDescription, Snippet


def _seq(i, frames, split="train"):
    return Sequence(f"s{i}", split, Snippet("cook", "kitchen", tuple(frames), source="test"))


def kitchen_frames(i):
    start = KeyframeDescription.build([("c", "chef"), ("d", "onion dispenser"), ("k", "counter")],
                                      [("c", "c", "standing")])
    held = KeyframeDescription.build([("c", "chef"), ("d", "onion dispenser"), ("k", "counter"), (f"o{i}", "onion")],
                                     [("c", "c", "walking"), ("c", f"o{i}", "hold")])
    down = KeyframeDescription.build([("c", "chef"), ("d", "onion dispenser"), ("k", "counter"), (f"o{i}", "onion")],
                                     [("c", "c", "standing"), (f"o{i}", "k", "above")])
    return [start, held, down]


def test_arrival_ways_and_signatures_are_learned_from_the_train_split():
    vocabulary = GeneratorVocabulary.from_sequences([_seq(i, kitchen_frames(i)) for i in range(5)])
    assert vocabulary.introductions_of("onion") == {("in", "hold", "chef")}
    assert vocabulary.introductions_of("chef") == frozenset()  # chefs never arrive after the first keyframe
    repeated, together = vocabulary.signatures_of("chef")
    assert frozenset({("self", "walking"), ("out", "hold")}) in together
    assert frozenset({("self", "walking"), ("self", "standing")}) not in together  # never both at once
    repeated, together = vocabulary.signatures_of("onion")
    assert frozenset({("in", "hold"), ("out", "above")}) not in together and not repeated


def test_an_inconsistent_way_of_arriving_makes_no_rule():
    odd = kitchen_frames(9)
    odd[1] = KeyframeDescription.build([("c", "chef"), ("d", "onion dispenser"), ("k", "counter"), ("o9", "onion")])
    sequences = [_seq(i, kitchen_frames(i)) for i in range(3)] + [_seq(9, odd), _seq(10, odd[:2])]
    # 2 of 5 onions arrive with no edge at all: the common way (held) covers 60%, too few for a rule
    assert GeneratorVocabulary.from_sequences(sequences).introductions_of("onion") == frozenset()
    other = kitchen_frames(9)
    other[1] = KeyframeDescription.build([("c", "chef"), ("d", "onion dispenser"), ("k", "counter"), ("o9", "onion")],
                                         [("o9", "k", "above")])
    sequences = [_seq(i, kitchen_frames(i)) for i in range(3)] + [_seq(9, other)]
    # two consistent ways (held, or put on a counter): both are ways
    assert GeneratorVocabulary.from_sequences(sequences).introductions_of("onion") == {("in", "hold", "chef"),
                                                                                     ("out", "above", "counter")}


def test_status_and_interaction_use_of_one_category_is_refused():
    g = KeyframeDescription.build([("a", "chef"), ("b", "chef")], [("a", "b", "walking"), ("a", "a", "walking")])
    with pytest.raises(DatasetError, match="both as statuses"):
        GeneratorVocabulary.from_sequences([_seq(0, [g])])


def test_signatures():
    g = KeyframeDescription.build([("c", "chef"), ("o", "onion")], [("c", "o", "hold"), ("c", "c", "walking")])
    assert sorted(signatures(g, "c")) == [("out", "hold"), ("self", "walking")]
    assert signatures(g, "o") == [("in", "hold")]


@pytest.mark.parametrize("seed", range(5))
def test_restricted_samples_keep_the_learned_structure(tiny_model, tiny_dataset, seed):
    vocabulary = tiny_model.vocabulary
    frames = generate(tiny_model.model, "serve food", rng=seed, max_keyframes=10).keyframes
    for k, frame in enumerate(frames):
        for node in frame.nodes:
            sigs = signatures(frame, node.id)
            repeated, together = vocabulary.signatures_of(node.category)
            assert all(sigs.count(s) == 1 or s in repeated for s in sigs)
            assert all(frozenset((a, b)) in together for a in set(sigs) for b in set(sigs) if a != b)
            ways = vocabulary.introductions_of(node.category)
            if k > 0 and node.id not in frames[k - 1] and ways:
                here = {("out", c, frame.node(e.target).category) if e.source == node.id
                        else ("in", c, frame.node(e.source).category)
                        for e in frame.edges if not e.is_self and node.id in (e.source, e.target) for c in e.categories}
                assert here & ways, (k, node)
    assert read_dataset(tiny_dataset)  # the fixture the model was trained on


def _at_frames(i, same: bool):
    """A chef on the side of one counter and looking at it (or, with ``same`` false, at the other one)."""
    return [KeyframeDescription.build([("c", "chef"), ("k", "counter"), ("m", "counter")],
                                      [("c", "k", "on the side of"), ("c", "k" if same else "m", "look at"),
                                       ("c", "c", "standing")])]


def test_interactions_that_always_share_a_target_become_a_rule():
    from generator.vocabulary import CO_TARGET_SUPPORT

    always = [_seq(i, _at_frames(i, True)) for i in range(CO_TARGET_SUPPORT)]
    vocabulary = GeneratorVocabulary.from_sequences(always)
    assert vocabulary.co_targets_of("chef") == {frozenset({"on the side of", "look at"})}
    assert vocabulary.co_targets_of("counter") == frozenset()
    assert GeneratorVocabulary.from_dict(vocabulary.to_dict()) == vocabulary
    # one exception, too little support, or the exception only outside the train split
    assert not GeneratorVocabulary.from_sequences(always + [_seq(99, _at_frames(99, False))]).co_targets_of("chef")
    assert not GeneratorVocabulary.from_sequences(always[1:]).co_targets_of("chef")
    assert GeneratorVocabulary.from_sequences(always + [_seq(99, _at_frames(99, False), "test")]).co_targets_of("chef")
    # a checkpoint written before the rule existed has none
    old = vocabulary.to_dict()
    del old["co_targets"]
    assert GeneratorVocabulary.from_dict(old).co_targets_of("chef") == frozenset()


def _co_target_breaks(vocabulary, frames) -> int:
    breaks = 0
    for frame in frames:
        for node in frame.nodes:
            pairs = vocabulary.co_targets_of(node.category)
            targets: dict[str, set] = {}
            for e in frame.edges:
                if e.source == node.id and not e.is_self:
                    for c in e.categories:
                        targets.setdefault(c, set()).add(e.target)
            for a in targets:
                for b in targets:
                    if a < b and frozenset((a, b)) in pairs and (targets[a] != targets[b] or len(targets[a]) > 1):
                        breaks += 1
    return breaks


def test_restricted_samples_keep_interactions_that_share_a_target_on_one_target():
    """The shipped kitchen model: a chef at one fixture looks at and touches that fixture; sampling the
    model's whole distribution does break the rule (so this test can fail)."""
    from pathlib import Path

    from generator.checkpoint import load_model

    trained = load_model(Path(__file__).resolve().parent.parent / "generator" / "models" / "kitchen.pt")
    assert trained.vocabulary.co_targets_of("chef")
    restricted = unrestricted = 0
    for seed in range(4):
        restricted += _co_target_breaks(trained.vocabulary, generate(trained.model, "cook onion soup", rng=seed,
                                                                     max_keyframes=10).keyframes)
        unrestricted += _co_target_breaks(trained.vocabulary, generate(trained.model, "cook onion soup", rng=seed,
                                                                       max_keyframes=10, restrict=False).keyframes)
    assert restricted == 0
    assert unrestricted > 0


def test_the_most_of_a_category_per_label_comes_from_the_train_split_and_survives_a_round_trip():
    from generator.dataset import Sequence
    from snippet.model import KeyframeDescription, Snippet

    two = KeyframeDescription.build([("t", "table"), ("u", "table"), ("c", "customer")], [])
    one = KeyframeDescription.build([("t", "table"), ("c", "customer"), ("d", "customer")], [])
    sequences = [Sequence("a", "train", Snippet("serve", "restaurant", (one,), source="x")),
                 Sequence("b", "test", Snippet("serve", "restaurant", (two,), source="x"))]
    vocabulary = GeneratorVocabulary.from_sequences(sequences)
    assert vocabulary.most_of("serve") == {"table": 1, "customer": 2}  # the test split's two tables do not count
    data = vocabulary.to_dict()
    assert GeneratorVocabulary.from_dict(data) == vocabulary
    del data["label_counts"]  # a checkpoint written before the field: no bound
    assert GeneratorVocabulary.from_dict(data).most_of("serve") == {}
