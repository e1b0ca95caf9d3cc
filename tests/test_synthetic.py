"""`snippet data synthetic`: every simulated sequence compiles against its venue's spec and is physically
consistent; the variety is real (customer counts, optional events, orders, interleavings); seeds reproduce."""

import collections
import json
from functools import cache
from pathlib import Path

import pytest

from app.cli import main
from constraints.compiler import compile_constraints
from dsl.spec import load_spec
from generator.data.synthetic import ALL, VENUES, simulate, simulate_one, venues
from generator.dataset import read_dataset
from generator.metrics import causality
from snippet.model import POSTURES

SPECS = Path(__file__).resolve().parent.parent / "specs"
LABELS = [(venue, label) for venue in VENUES for label, _ in venue.labels]
CUSTOMER_LABELS = [(venue, label) for venue, label in LABELS if venue.stem != "kitchen"]  # the kitchen has chefs
SEEDS = range(60)
PEOPLE = {"customer", "audience member"}  # the one to four varied per sequence


@cache
def spec_of(stem: str):
    return load_spec(SPECS / f"{stem}.yaml")


@cache
def sample(label: str) -> tuple:
    return tuple(simulate_one(label, 0, i) for i in SEEDS)


def facts(frame) -> set[tuple[str, str, str]]:
    return {(e.source, c, e.target) for e in frame.edges for c in e.categories}


def people(snippet) -> set[str]:
    return {n.id for f in snippet.keyframes for n in f.nodes if n.category in PEOPLE}


def left_before_the_end(snippet) -> set[str]:
    """People present in some keyframe and absent from a later one (the scene goes on without them)."""
    last = snippet.keyframes[-1]
    return {p for p in people(snippet) if p not in last}


def ever(snippet, u=None, category=None, v=None) -> bool:
    return any((u is None or f[0] == u) and (category is None or f[1] == category) and (v is None or f[2] == v)
               for frame in snippet.keyframes for f in facts(frame))


# -- the venues' vocabularies -----------------------------------------------------------------------------


def test_simulated_venues_are_the_shipped_specs():
    for venue in VENUES:
        assert spec_of(venue.stem).venue == venue.name
    assert sorted(label for _, label in LABELS) == ["barber service", "cook burger", "front desk reception",
                                                    "prepare cake", "presentation", "serve food", "serve wine",
                                                    "take orders"]
    assert [v.name for v in venues("presentation")] == [v.name for v in venues("presentation room")]


@pytest.mark.parametrize("venue, label", LABELS, ids=[label for _, label in LABELS])
def test_every_sequence_compiles_against_its_venue_spec(venue, label):
    spec = spec_of(venue.stem)
    for seed, snippet in zip(SEEDS, sample(label), strict=True):
        assert snippet.label == label and snippet.venue == spec.venue and snippet.source == "synthetic"
        compiled = compile_constraints(spec, snippet.keyframes)  # raises on any category the spec lacks
        assert compiled.n_frames == len(snippet.keyframes) >= 2, seed
    # other seeds of the command line too
    for seed in (1, 12345, -3):
        for i in range(10):
            compile_constraints(spec, simulate_one(label, seed, i).keyframes)


@pytest.mark.parametrize("venue, label", LABELS, ids=[label for _, label in LABELS])
def test_every_keyframe_is_physically_consistent(venue, label):
    spec = spec_of(venue.stem)
    characters = {name for name, c in spec.categories.items() if c.kind == "character"}
    postures = set(POSTURES) & set(spec.edges)
    for snippet in sample(label):
        for k, frame in enumerate(snippet.keyframes):
            where = f"{label} keyframe {k}"
            for node in frame.nodes:
                if node.category in characters:  # exactly one posture
                    assert len(frame.statuses(node.id) & postures) == 1, (where, node.id)
                    seats = [t for s, c, t in facts(frame) if s == node.id and c == "sit on"]
                    assert len(seats) <= 1 and (bool(seats) == ("sitting" in frame.statuses(node.id))
                                                or "sitting" not in postures), (where, node.id)
                    gaze = {t for s, c, t in facts(frame) if s == node.id and c in ("look at", "talk to")}
                    assert len(gaze) <= 1, (where, node.id, gaze)  # one head direction
                else:  # held, lying on a surface or worn: one place per item
                    places = [f for f in facts(frame) if (f[1] in ("hold", "wear") and f[2] == node.id)
                              or (f[1] == "above" and f[0] == node.id)]
                    assert len(places) <= 1, (where, places)
            for s, c, t in facts(frame):
                if c == "belong":  # an item lying on a surface, owned by a character
                    assert frame.node(t).category in characters, (where, s, t)
                    assert any(u == s and cc == "above" for u, cc, _ in facts(frame)), (where, s)
                if c == "talk to":  # the listener faces the speaker
                    assert frame.has(t, s, "talk to") or frame.has(t, s, "look at"), (where, s, t)


# -- variety ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("venue, label", CUSTOMER_LABELS, ids=[label for _, label in CUSTOMER_LABELS])
def test_sequences_differ_and_have_one_to_four_people(venue, label):
    snippets = sample(label)
    structures = {tuple(frame.structure() for frame in s.keyframes) for s in snippets}
    assert len(structures) >= 0.9 * len(snippets)
    counts = collections.Counter(len(people(s)) for s in snippets)
    assert set(counts) == {1, 2, 3, 4}, counts
    assert min(counts.values()) >= 5, counts
    lengths = {len(s.keyframes) for s in snippets}
    assert len(lengths) >= 4, lengths  # different lengths, not one template


def share(snippets, event) -> float:
    return sum(bool(event(s)) for s in snippets) / len(snippets)


def staff_of(snippet) -> str:
    return next(n.id for f in snippet.keyframes for n in f.nodes if n.category in ("waiter", "waitress"))


def called(snippet) -> bool:
    """A customer talks to the staff while the staff is walking (calling them over)."""
    staff = staff_of(snippet)
    return any(staff in f and "walking" in f.statuses(staff) and any(
        f.has(c, staff, "talk to") for c in people(snippet) if c in f) for f in snippet.keyframes)


def first_frame(snippet, node_id: str) -> int:
    return next(k for k, f in enumerate(snippet.keyframes) if node_id in f)


def first_to_order(snippet) -> str | None:
    return next((c for f in snippet.keyframes for c in sorted(people(snippet))
                 if c in f and "ordering" in f.statuses(c)), None)


EVENTS = {
    "take orders": {
        "calling the staff": called,
        "leaving early": left_before_the_end,
        "menus collected": lambda s: ever(s, u=staff_of(s), category="hold"),
        "a waitress": lambda s: staff_of(s) == "waitress",
    },
    "serve food": {
        "leaving early": left_before_the_end,
        "drinking": lambda s: ever(s, category="drinking"),
        "a shared basket": lambda s: any("bread" in f for f in s.keyframes),
        "calling the staff": called,
        "two plates in one trip": lambda s: any(sum(f.has(staff_of(s), p, "hold") for p in ("plate1", "plate2",
                                                "plate3", "plate4") if p in f) == 2 for f in s.keyframes),
    },
    "serve wine": {
        "a customer declines": lambda s: any(not ever(s, category="in contact with", v=f"glass{c[8:]}")
                                             for c in people(s)),
        "calling the staff back": called,
        "the bottle left on the table": lambda s: ever(s, u="bottle", category="above"),
        "a glass held up for pouring": lambda s: any(f.has(staff_of(s), g, "in contact with") and any(
            f.has(c, g, "hold") for c in people(s) if c in f) for f in s.keyframes for g in
            (e.target for e in f.edges)),
    },
    "front desk reception": {
        "a guide": lambda s: any("waiter" in f for f in s.keyframes),
        "giving up in the queue": lambda s: any(not ever(s, u=c, category="on the side of") for c in people(s)),
        "a customer without a bag": lambda s: len(people(s)) > sum(1 for i in range(1, 5) if any(
            f"bag{i}" in f for f in s.keyframes)),
        "arriving during a service": lambda s: any(sum(1 for c in people(s) if c in f) >= 2 and any(
            "walking" in f.statuses(c) for c in people(s) if c in f) for f in s.keyframes),
        "signing on the desk": lambda s: any("writing" in f.statuses(c) for f in s.keyframes for c in people(s)
                                             if c in f),
    },
    "barber service": {
        "leaving before the chair": lambda s: any(c in left_before_the_end(s) and not ever(s, u=c, category="wear")
                                                  for c in people(s)),
        "arriving during a service": lambda s: any(
            any(f.has(other, "barber_chair", "sit on") for other in people(s) if other in f)
            for c in people(s) for f in [s.keyframes[first_frame(s, c)]]),
        "applying gel": lambda s: ever(s, category="applying gel"),
        "no combing": lambda s: not ever(s, category="combing"),
        "small talk": lambda s: any(f.has("barber", c, "talk to") and f.has(c, "barber_chair", "sit on")
                                    for f in s.keyframes for c in people(s) if c in f),
    },
    "presentation": {
        "a raised hand": lambda s: ever(s, category="raising hand"),
        "a late arrival": lambda s: any("walking" in f.statuses(m) for f in s.keyframes for m in people(s) if m in f),
        "leaving early": left_before_the_end,
        "whispering": lambda s: any(f.has(a, b, "talk to") for f in s.keyframes for a in people(s) for b in people(s)
                                    if a in f and b in f),
        "applause": lambda s: ever(s, category="clapping"),
        "no applause": lambda s: not ever(s, category="clapping"),
    },
}
KITCHEN_EVENTS = {
    "one chef": lambda s: len(chefs(s)) == 1,
    "three chefs": lambda s: len(chefs(s)) == 3,
    "a counter stop": lambda s: counter_stops(s) > 0,
    "handed over": lambda s: any(len({h for h, _, j in all_facts(s, "hold") if j == i}) >= 2 for i in items(s)),
    "a leftover on a counter": lambda s: any(c == "above" and kind(s.keyframes[0], v) == "counter"
                                             for _, c, v in facts(s.keyframes[0])),
    "a chef turns to another": lambda s: any(c == "look at" and kind(f, v) == "chef" for f in s.keyframes
                                             for _, c, v in facts(f)),
    "walking": lambda s: ever(s, category="walking"),
    "two chefs acting at once": lambda s: any(len(actors(f)) >= 2 for f in s.keyframes),
}
EVENTS["prepare cake"] = {**KITCHEN_EVENTS, "two in one trip": lambda s: any(
    len([1 for h, _, _ in facts_of(f, "hold") if h == c]) == 2 for f in s.keyframes for c in chefs(s))}
EVENTS["cook burger"] = {**KITCHEN_EVENTS, "no lettuce": lambda s: not any(kind(f, n.id) == "lettuce" for f in
                                                                             s.keyframes for n in f.nodes),
                         "two chopping boards": lambda s: sum(kind(s.keyframes[0], n.id) == "chopping board"
                                                              for n in s.keyframes[0].nodes) == 2}


@pytest.mark.parametrize("label", sorted(EVENTS))
def test_optional_events_occur_but_not_always(label):
    snippets = sample(label)
    for name, event in EVENTS[label].items():
        assert 0.02 <= share(snippets, event) <= 0.98, (label, name, share(snippets, event))


def test_customers_are_served_in_different_orders():
    firsts = collections.Counter(first_to_order(s) for s in sample("take orders") if len(people(s)) >= 3)
    assert len(firsts) >= 3, firsts  # not always the first seat


# -- the kitchen ----------------------------------------------------------------------------------------------

KITCHEN = [label for venue, label in LABELS if venue.stem == "kitchen"]
APPLIANCES = {"mixer": "batter", "oven": "cake", "frying pan": "meat"}  # and what waits ready in each
CHOPPED = {"prepare cake": {"honeycomb"}, "cook burger": {"meat", "lettuce"}}
PRODUCT = {"prepare cake": "cake", "cook burger": "burger"}


@cache
def kitchen_fixtures() -> frozenset[str]:
    return frozenset(n for n, c in spec_of("kitchen").categories.items() if c.kind == "furniture")


FIXTURES = kitchen_fixtures()


def kind(frame, node_id: str) -> str:
    return frame.node(node_id).category


def FIXTURE_IDS(frame) -> list[str]:  # noqa: N802 (reads like the constant it complements)
    return [n.id for n in frame.nodes if n.category in FIXTURES]


def chefs(snippet) -> set[str]:
    return {n.id for f in snippet.keyframes for n in f.nodes if n.category == "chef"}


def items(snippet) -> set[str]:
    return {n.id for f in snippet.keyframes for n in f.nodes if n.category not in FIXTURES | {"chef"}}


def facts_of(frame, category: str) -> list[tuple[str, str, str]]:
    return [f for f in facts(frame) if f[1] == category]


def all_facts(snippet, category: str) -> set[tuple[str, str, str]]:
    return {f for frame in snippet.keyframes for f in facts_of(frame, category)}


def actors(frame) -> set[str]:
    """Chefs in contact with a fixture: the ones acting in this keyframe."""
    return {u for u, _, v in facts_of(frame, "in contact with") if kind(frame, u) == "chef" and kind(frame, v) in
            FIXTURES}


def was_held(snippet, k: int, item: str) -> bool:
    return any(frame.has(h, item, "hold") for frame in snippet.keyframes[:k] for h in chefs(snippet) if h in frame)


def counter_stops(snippet) -> int:
    """Counters items were put on after being held; the burger's dish waits on one to be filled."""
    stops = {(i, c) for k, frame in enumerate(snippet.keyframes) for i, cc, c in facts(frame)
             if cc == "above" and kind(frame, c) == "counter" and was_held(snippet, k, i)}
    return len(stops) - (snippet.label == "cook burger")


def place_of(frame, item: str) -> list[tuple[str, str]]:
    """Every place of ``item``: ("hold", chef), ("above", surface), ("inside", container)."""
    return ([("hold", u) for u, c, v in facts(frame) if c == "hold" and v == item]
            + [(c, v) for u, c, v in facts(frame) if u == item and c in ("above", "inside")])


@pytest.mark.parametrize("label", KITCHEN)
def test_kitchen_keyframes_keep_the_games_physics(label):
    """One place per item, one item per hand, one tile per chef, and statuses only where they make sense."""
    spec = spec_of("kitchen")
    produces = {name: c.produces for name, c in spec.categories.items()}
    for i, snippet in enumerate(sample(label)):
        for k, frame in enumerate(snippet.keyframes):
            where = (label, i, k)
            for node in frame.nodes:
                if node.category in FIXTURES or node.category == "chef":
                    continue
                places = place_of(frame, node.id)
                assert len(places) == 1, (where, node.id, places)  # held by one chef at most, or lying somewhere
                how, at = places[0]
                if how == "above":
                    assert spec.categories[kind(frame, at)].tops, (where, node.id, at)
                if how == "inside":
                    assert "container" in spec.categories[kind(frame, at)].roles, (where, node.id, at)
            on_top = collections.Counter(v for u, c, v in facts(frame) if c == "above" and kind(frame, v) != "dish")
            assert all(n == 1 for n in on_top.values()), (where, on_top)  # one item per counter or board
            for chef in (n.id for n in frame.nodes if n.category == "chef"):
                mine = [(c, v) for u, c, v in facts(frame) if u == chef and v != chef]
                assert len([v for c, v in mine if c == "hold"]) <= 2, (where, chef)  # one item in each hand
                sides = [v for c, v in mine if c == "on the side of"]
                assert len(sides) <= 1 and all(kind(frame, v) in FIXTURES for v in sides), (where, chef, sides)
                for c, v in mine:
                    if c == "in contact with":  # acting on a fixture: at it and facing it
                        assert frame.has(chef, v, "on the side of") and frame.has(chef, v, "look at"), (where, v)
                    if c == "on the side of" and not any(kind(frame, t) == "chef" for cc, t in mine if cc == "look at"):
                        assert frame.has(chef, v, "look at"), (where, chef, v)
                if "chopping" in frame.statuses(chef):  # at a board, with an item on it
                    boards = [v for c, v in mine if c == "in contact with" and kind(frame, v) == "chopping board"]
                    assert boards and any(frame.has(x, boards[0], "above") for x in items(snippet) if x in frame), where
            crowd = collections.Counter(v for _, c, v in facts(frame) if c == "on the side of")
            assert max(crowd.values(), default=0) <= 2, (where, crowd)  # two chefs to a tile
            assert all(n == 1 for n in collections.Counter(v for _, v in
                       [(u, v) for u, c, v in facts(frame) if c == "in contact with" and u in actors(frame)]).values())
            for node in frame.nodes:
                statuses = frame.statuses(node.id)
                if "cooking" in statuses:  # an appliance with something in it
                    assert node.category in APPLIANCES and any(frame.has(x, node.id, "inside") for x in
                                                               items(snippet) if x in frame), where
                if "ready" in statuses:  # a product waiting in the appliance that makes it (or the fried meat)
                    pan = [v for _, c, v in facts(frame) if c == "inside" and _ == node.id]
                    assert len(pan) == 1 and APPLIANCES.get(kind(frame, pan[0])) == node.category, (where, node.id)
                    assert node.category in produces[kind(frame, pan[0])] or node.category == "meat"


@pytest.mark.parametrize("label", KITCHEN)
def test_every_added_item_comes_from_its_source(label):
    """A new ingredient or dish is held by the chef at the dispenser that produces it; batter and cake
    appear inside their appliance as its ingredients vanish; a burger inside the carried dish at the pan as
    the meat, the bun and the lettuce vanish. Nothing else arrives: the evaluation's causality is clean."""
    spec = spec_of("kitchen")
    sequences = sample(label)
    report = causality(spec, [s.keyframes for s in sequences])
    assert report.added >= 3 * len(sequences) and report.uncaused == 0, report
    for i, snippet in enumerate(sequences):
        for k in range(1, len(snippet.keyframes)):
            before, frame = snippet.keyframes[k - 1], snippet.keyframes[k]
            for node in frame.nodes:
                if node.id in before:
                    continue
                where, category = (label, i, k, node.id), node.category
                (how, at), = place_of(frame, node.id)
                if category in ("batter", "cake"):
                    assert how == "inside" and category in spec.categories[kind(frame, at)].produces, where
                    gone = [x for x in items(snippet) if x in before and before.has(x, at, "inside")]
                    assert gone and not any(x in frame for x in gone), where  # its ingredients became it
                    assert "cooking" in before.statuses(at) and "cooking" not in frame.statuses(at), where
                elif category == "burger":
                    assert how == "inside" and kind(frame, at) == "dish", where
                    chef = next(u for u, c, v in facts(frame) if c == "hold" and v == at)
                    pan = next(v for u, c, v in facts(frame) if u == chef and c == "in contact with")
                    assert kind(frame, pan) == "frying pan", where
                    parts = [x for x in items(snippet) if x in before and (before.has(x, at, "inside")
                                                                           or before.has(x, pan, "inside"))]
                    assert sorted(kind(before, x) for x in parts) in (["bun", "lettuce", "meat"], ["bun", "meat"])
                    assert not any(x in frame for x in parts), where
                else:
                    assert how == "hold", where
                    sources = [v for u, c, v in facts(frame) if u == at and c == "in contact with"]
                    assert len(sources) == 1 and spec.categories[kind(frame, sources[0])].produces == {category}, \
                        where
        # the scene opens with, at most, one ingredient left on a counter (and what the first actions took)
        first = snippet.keyframes[0]
        lying = [x for x in items(snippet) if x in first and place_of(first, x)[0][0] != "hold"]
        assert len(lying) <= 1 and all(kind(first, place_of(first, x)[0][1]) == "counter" for x in lying)


@pytest.mark.parametrize("label", KITCHEN)
def test_the_recipe_is_followed_and_served(label):
    """Chopped ingredients are chopped on a board before they are used; the product is served in a dish
    on the serving window, then dish and food are gone; every chef of a two-chef kitchen usually works."""
    for i, snippet in enumerate(sample(label)):
        frames = snippet.keyframes
        product = PRODUCT[label]
        served = frames[-2]
        dish = next(u for u, c, v in facts(served) if c == "above" and kind(served, v) == "serving window")
        assert kind(served, dish) == "dish" and any(kind(served, u) == product and served.has(u, dish, "inside")
                                                    for u, _, _ in facts(served)), (label, i)
        assert not any(n.category in ("dish", product) for n in frames[-1].nodes), (label, i)
        assert sum(any(n.category == product for n in f.nodes) for f in frames) >= 2
        for x in items(snippet):
            category = next(kind(f, x) for f in frames if x in f)
            if category not in CHOPPED[label]:
                continue
            chopped = [k for k, f in enumerate(frames) if x in f and any(
                f.has(x, b, "above") and kind(f, b) == "chopping board" and any(
                    f.has(c, b, "in contact with") and "chopping" in f.statuses(c) for c in chefs(snippet) if c in f)
                for b in FIXTURE_IDS(f))]
            used = [k for k, f in enumerate(frames) if x in f and any(
                f.has(x, v, "inside") and kind(f, v) in ("mixer", "frying pan", "dish") for v in FIXTURE_IDS(f) +
                [n.id for n in f.nodes if n.category == "dish"])]
            assert chopped and used and max(chopped) < min(used), (label, i, x, chopped, used)
    pairs = [s for s in sample(label) if len(chefs(s)) == 2]
    both = [s for s in pairs if all(any(c in actors(f) for f in s.keyframes) for c in chefs(s))]
    assert len(both) >= 0.8 * len(pairs), (len(both), len(pairs))


@pytest.mark.parametrize("label", KITCHEN)
def test_kitchen_sequences_vary(label):
    snippets = sample(label)
    structures = {tuple(frame.structure() for frame in s.keyframes) for s in snippets}
    assert len(structures) == len(snippets)
    counts = collections.Counter(len(chefs(s)) for s in snippets)
    assert set(counts) == {1, 2, 3} and counts.most_common(1)[0][0] == 2, counts
    lengths = [len(s.keyframes) for s in snippets]
    assert len(set(lengths)) >= 5 and 14 <= sum(lengths) / len(lengths) <= 24, lengths  # the paper's 19 and 21
    # the division of work changes: who first takes the chopped ingredient
    chopped = {"prepare cake": "honeycomb", "cook burger": "meat"}[label]
    takers = collections.Counter(next(u for f in s.keyframes for u, c, v in facts(f) if c == "hold"
                                      and kind(f, v) == chopped) for s in snippets if len(chefs(s)) >= 2)
    assert takers["chef1"] >= 5 and takers["chef2"] >= 5, takers


# -- seeds and the command ----------------------------------------------------------------------------------


def test_a_sequence_depends_only_on_seed_label_and_index():
    few, more = simulate("barber", sequences=3, seed=5), simulate("barber", sequences=6, seed=5)
    assert few == more[:3]
    assert simulate("barber", sequences=3, seed=6) != few
    assert simulate_one("serve wine", 5, 2) == simulate_one("serve wine", 5, 2)


def test_same_seed_same_bytes_different_seed_different_sequences(tmp_path, capsys):
    paths = {}
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        paths[name] = tmp_path / f"{name}.jsonl"
        assert main(["data", "synthetic", "--venue", "restaurant", "-o", str(paths[name]), "--sequences", "8",
                     "--seed", str(seed)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"wrote {paths['a']}: 24 sequences, ")
    assert paths["a"].read_bytes() == paths["b"].read_bytes()
    a, c = read_dataset(paths["a"]), read_dataset(paths["c"])
    assert [s.id for s in a] == [s.id for s in c]
    assert sum(x.snippet.keyframes != y.snippet.keyframes for x, y in zip(a, c, strict=True)) >= 20
    records = [json.loads(line) for line in paths["a"].read_text().splitlines()]
    assert {r["source"] for r in records} == {"synthetic"} and {r["venue"] for r in records} == {"restaurant"}
    assert collections.Counter(r["label"] for r in records) == {"take orders": 8, "serve food": 8, "serve wine": 8}


def test_venue_by_spec_name_or_file_stem_or_all(tmp_path, capsys):
    by_name, by_stem, every = tmp_path / "name.jsonl", tmp_path / "stem.jsonl", tmp_path / "all.jsonl"
    assert main(["data", "synthetic", "--venue", "presentation room", "-o", str(by_name), "--sequences", "3"]) == 0
    assert main(["data", "synthetic", "--venue", "presentation", "-o", str(by_stem), "--sequences", "3"]) == 0
    assert by_name.read_bytes() == by_stem.read_bytes()
    assert main(["data", "synthetic", "--venue", ALL, "-o", str(every), "--sequences", "4"]) == 0
    sequences = read_dataset(every)
    assert len(sequences) == 4 * len(LABELS) and {s.snippet.venue for s in sequences} == {v.name for v in VENUES}
    assert {s.split for s in sequences} <= {"train", "validation", "test"}


def test_unknown_venue_is_one_message_and_exit_2(tmp_path, capsys):
    out = tmp_path / "x.jsonl"
    assert main(["data", "synthetic", "--venue", "garage", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == ("error: --venue: no simulated venue 'garage'; choose one of all, barber, barber shop, "
                   "kitchen, presentation, presentation room, reception, restaurant\n")
    assert not out.exists()


def test_an_output_that_cannot_be_written_is_one_message(tmp_path, capsys):
    assert main(["data", "synthetic", "--venue", "barber", "-o", str(tmp_path), "--sequences", "2"]) == 2
    assert capsys.readouterr().err == f"error: {tmp_path}: is a folder; give a file name to write\n"
    assert list(tmp_path.iterdir()) == []  # no temporary file left behind
