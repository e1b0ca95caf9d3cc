"""`snippet data synthetic`: every simulated sequence compiles against its venue's spec and is physically
consistent; the variety is real (customer counts, optional events, orders, interleavings); seeds reproduce."""

import collections
import json
from functools import cache
from pathlib import Path

import pytest

from constraints.compiler import compile_constraints
from dsl.spec import load_spec
from generator.data.synthetic import ALL, VENUES, simulate, simulate_one, venues
from generator.dataset import read_dataset
from snippet.cli import main

SPECS = Path(__file__).resolve().parent.parent / "specs"
LABELS = [(venue, label) for venue in VENUES for label, _ in venue.labels]
SEEDS = range(60)
POSTURES = {"walking", "standing", "sitting"}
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
    assert sorted(label for _, label in LABELS) == ["barber service", "front desk reception", "presentation",
                                                    "serve food", "serve wine", "take orders"]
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
    postures = POSTURES & set(spec.edges)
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


@pytest.mark.parametrize("venue, label", LABELS, ids=[label for _, label in LABELS])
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


@pytest.mark.parametrize("label", sorted(EVENTS))
def test_optional_events_occur_but_not_always(label):
    snippets = sample(label)
    for name, event in EVENTS[label].items():
        assert 0.02 <= share(snippets, event) <= 0.98, (label, name, share(snippets, event))


def test_customers_are_served_in_different_orders():
    firsts = collections.Counter(first_to_order(s) for s in sample("take orders") if len(people(s)) >= 3)
    assert len(firsts) >= 3, firsts  # not always the first seat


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
    assert len(sequences) == 24 and {s.snippet.venue for s in sequences} == {v.name for v in VENUES}
    assert {s.split for s in sequences} <= {"train", "validation", "test"}


def test_unknown_venue_is_one_message_and_exit_2(tmp_path, capsys):
    out = tmp_path / "x.jsonl"
    assert main(["data", "synthetic", "--venue", "kitchen", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == ("error: --venue: no simulated venue 'kitchen'; choose one of all, barber, barber shop, "
                   "presentation, presentation room, reception, restaurant\n")
    assert not out.exists()


def test_an_output_that_cannot_be_written_is_one_message(tmp_path, capsys):
    assert main(["data", "synthetic", "--venue", "barber", "-o", str(tmp_path), "--sequences", "2"]) == 2
    assert capsys.readouterr().err == f"error: {tmp_path}: is a folder; give a file name to write\n"
    assert list(tmp_path.iterdir()) == []  # no temporary file left behind
