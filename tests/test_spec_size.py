"""Loading a large vocabulary (issue 14): the type check meets each group of categories it cannot tell apart once,
and the YAML goes through libyaml; neither may change what is reported. Each broken spec below fails with the
same message at the same place as the plain double loop over every category pair, and both YAML parsers give the
same document. (The timing itself is benchmarks/bench_spec_size.py's, not a test's.)"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from dsl import source
from dsl.errors import SpecError
from dsl.spec import _Checker, parse_spec

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_spec_size import make_spec  # noqa: E402

BASE = make_spec(120)


def _edge(text: str, name: str, body: str) -> str:
    """``text`` with one more interaction category."""
    return text.replace("\nrules:\n", f"\n  {name}:\n    reverse: {name} (reverse)\n{body}rules:\n", 1)


BROKEN = {
    "a parent without the anchor, deep in the vocabulary": _edge(
        BASE, "lean on", "    when: u is \"item 37\" and v is furniture\n    templates:\n"
        "      - {kind: attachment, parent: v, anchor: seat}\n"),
    "an attribute the category lacks": _edge(
        BASE, "sit near", "    when: u is character and v is furniture\n    templates:\n"
        "      - {kind: position, D: 0.3, d: 'dist(u.position, v.seat)', when: v is not \"furniture 0\"}\n"),
    "a side some category lacks": _edge(
        BASE, "beside", "    when: u is item and v is item\n    templates:\n"
        "      - {kind: position, D: 0.3, d: 'dist(u.position, nearest(v.side(left), u.position))'}\n"),
    "a division by zero for one category": _edge(
        BASE, "scaled", "    when: u is staff and v is item\n    templates:\n"
        "      - {kind: position, D: 1.0, d: 'dist(u.position, v.position) / (v.radius - 0.031)'}\n"),
    "a static D dividing by zero": _edge(
        BASE, "spaced", "    when: u is item and v is guest\n    templates:\n"
        "      - {kind: position, D: '1 / (u.radius - 0.031)', d: 'dist(u.position, v.position)'}\n"),
    "a side rule for a side a category lacks": BASE.replace(
        "  sides:\n", "  sides:\n    - {edges: [next to], when: u is item and v is item, side: front}\n", 1),
    "a region rule for a point a category lacks": BASE.replace(
        "  regions:\n", "  regions:\n    - {edges: [face], when: v is furniture, point: seat}\n", 1),
    "an implicit rule adding what its edge forbids": BASE.replace(
        "implicit:\n", "implicit:\n  - {name: drift, when: u is item and had(next to), add: hold}\n", 1),
}


def _plain_groups(self, lens, divisors=frozenset()):
    return [[category] for category in self.categories.values()]  # every category a group of its own


def _error(text: str) -> SpecError:
    with pytest.raises(SpecError) as info:
        parse_spec(text, "big.yaml")
    return info.value


@pytest.mark.parametrize("name", sorted(BROKEN))
def test_the_grouped_check_reports_what_the_plain_loop_reports(name, monkeypatch):
    grouped = _error(BROKEN[name])
    monkeypatch.setattr(_Checker, "category_groups", _plain_groups)
    plain = _error(BROKEN[name])
    assert (grouped.message, grouped.line, grouped.column) == (plain.message, plain.line, plain.column)
    assert str(grouped) == str(plain)


def test_the_broken_specs_fail_past_the_first_categories():
    # the first failing pair is not the first pair of the loop: a shortcut that checked only the first
    # categories, or the first of a wrong grouping, would report another one or none
    assert "'item 37'" in _error(BROKEN["a parent without the anchor, deep in the vocabulary"]).message
    assert "'item 1'" in _error(BROKEN["a side some category lacks"]).message
    assert "'item 1'" in _error(BROKEN["a division by zero for one category"]).message
    assert "'furniture 2'" in _error(BROKEN["an attribute the category lacks"]).message


def test_a_valid_large_spec_checks_the_same_either_way(monkeypatch):
    spec = parse_spec(BASE, "big.yaml")
    assert len(spec.categories) == 120 and len(spec.edges) == 30
    monkeypatch.setattr(_Checker, "category_groups", _plain_groups)
    assert parse_spec(BASE, "big.yaml").categories.keys() == spec.categories.keys()


def _document(text: str, fast: bool, monkeypatch) -> source.Document:
    with monkeypatch.context() as patch:
        if not fast:
            patch.setattr(source, "_FastLoader", None)
        return source.load_document(text, "x.yaml")


@pytest.mark.parametrize("path", sorted((ROOT / "specs").glob("*.yaml")) + [ROOT / "docs/examples/cafe-bar.yaml"],
                         ids=lambda p: p.name)
def test_libyaml_and_pyyaml_give_the_same_document(path, monkeypatch):
    text = path.read_text(encoding="utf-8")
    fast, slow = _document(text, True, monkeypatch), _document(text, False, monkeypatch)
    assert fast.data == slow.data
    assert fast.places == slow.places and fast.key_places == slow.key_places and fast.spans == slow.spans


@pytest.mark.parametrize("text", ["\ufeffvenue: x\nnodes: {a: {kind: character}}\n",
                                  "venue: 'é'\nnodes:\n  \"日本\": {kind: item}\r\n  b: c\x85",
                                  "a: [1, 2\n", "a:\n\t- b\n", "a: \x07\n", "a: b: c\n"])
def test_libyaml_leaves_what_it_does_not_mirror_to_pyyaml(text, monkeypatch):
    def outcome(fast):
        try:
            document = _document(text, fast, monkeypatch)
        except SpecError as error:
            return str(error)
        return document.data, document.places, document.spans
    assert outcome(True) == outcome(False)
