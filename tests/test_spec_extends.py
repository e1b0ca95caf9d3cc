"""A spec that extends another: what it inherits, what replaces what, and errors in the file they were written in."""

import math
import os

import pytest

from constraints.testing import cost, costs, place
from dsl.errors import SpecError
from dsl.spec import load_spec

HEADER = "format: activity-snippets/spec\nversion: 1\nvenue: {venue}\n"

BASE = HEADER.format(venue="base") + """\
room: {size: [6.0, 4.0], center: desk, doors: [{at: [0.0, -2.0], width: 0.9}]}
characters:
  hand: {height: 1.0, offset: [0.3, -0.15]}
walking: {clearance: 0.1}
nodes:
  person: {kind: character, roles: [staff]}
  desk: {kind: furniture, footprint: {box: [1.0, 0.6]}, tops: {top: {height: 0.75}}}
  cup: {kind: item, footprint: {circle: 0.05}}
edges:
  near:
    reverse: near of
    templates:
      - {kind: position, D: 0.5, d: "dist(u.position, v.position)"}
  hold:
    reverse: held by
    when: u is character and v is item
    templates:
      - {kind: attachment, parent: u, anchor: hand}
rules:
  sides:
    - {when: u is staff and v is desk, side: back}
implicit:
  - {name: keep near, when: u is character and had(hold) and not has(hold), add: near}
  - {name: stay near, when: u is character and will(hold) and not has(hold), add: near}
descriptions:
  - {name: one cup in hand, links: [hand], role: parent, at most: 1}
"""

OWN = HEADER.format(venue="own") + """\
extends: base.yaml
room: {size: [8.0, 4.0]}  # the door at y = -2 stays on a wall
characters:
  hands: [{height: 1.1, offset: [0.3, -0.2]}, {height: 1.1, offset: [0.3, 0.2]}]
nodes:
  desk: {kind: furniture, footprint: {box: [2.0, 0.8]}, tops: {top: {height: 0.9}}}
  lamp: {kind: furniture, footprint: {circle: 0.2}}
edges:
  near:
    reverse: near of
    templates:
      - {kind: position, D: 1.5, d: "dist(u.position, v.position)"}
rules:
  sides:
    - {when: u is staff and v is desk, side: front}
implicit:
  - {name: stay near, when: u is character and will(hold) and not has(hold), add: near}
  - {name: by the lamp, when: u is character and v is lamp, add: near}
"""


def write(folder, name: str, text: str) -> str:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return str(path)


@pytest.fixture
def pair(tmp_path):
    write(tmp_path, "base.yaml", BASE)
    return tmp_path, load_spec(write(tmp_path, "own.yaml", OWN))


def test_what_a_spec_inherits_and_what_its_own_entries_replace(pair):
    _, spec = pair
    assert spec.venue == "own"
    # nodes by name: desk replaced in place, lamp after the base's
    assert list(spec.categories) == ["person", "desk", "cup", "lamp"]
    assert spec.categories["desk"].footprint.size == (2.0, 0.8) and spec.categories["desk"].tops["top"].height == 0.9
    # edges by name: near replaced, hold inherited
    assert spec.edges["near"].templates[0].D == 1.5 and spec.edges["hold"].templates[0].anchor == "hand"
    # room by key: the size replaced, the centre and the door kept
    assert spec.room_size == (8.0, 4.0) and spec.center == "desk" and spec.room.doors[0].at == (0.0, -2.0)
    # characters by key: hands replace the base's hand
    assert [h.height for h in spec.categories["person"].hands] == [1.1, 1.1]
    assert spec.walking_clearance == 0.1
    # implicit by name: 'stay near' replaced where it stood, 'by the lamp' appended
    assert [r.name for r in spec.implicit] == ["keep near", "stay near", "by the lamp"]
    # side rules: its own first, so it wins
    assert [r.side for r in spec.side_rules] == ["front", "back"]
    assert "one cup in hand" in [r.name for r in spec.description_rules]


def test_the_merged_spec_costs_what_its_own_templates_say(pair):
    folder, spec = pair
    u, v = place("person", 1.2, 0.0), place("cup", 0.0, 0.0)
    # the base's near (D = 0.5) costs at 1.2 m, the own one (D = 1.5) does not
    assert cost(load_spec(folder / "base.yaml"), "near", u, v) == pytest.approx(1 - math.exp(0.5 - 1.2))
    assert cost(spec, "near", u, v) == 0.0
    # the own side rule (front, +x) decides for a staff member at the desk: 0.5 m in front of the 2.0 m deep desk
    assert costs(spec, "near", place("person", 1.5, 0.0), place("desk"))["position"] == 0.0
    assert costs(spec, "near", place("person", -2.6, 0.0), place("desk"))["position"] > 0.5


def test_an_error_in_the_base_points_into_the_base(tmp_path):
    base = write(tmp_path, "base.yaml", BASE.replace("add: near}\n  - {name: stay", "add: neer}\n  - {name: stay"))
    own = write(tmp_path, "own.yaml", OWN)
    with pytest.raises(SpecError) as caught:
        load_spec(own)
    error = caught.value
    assert error.path == base and error.message.startswith("implicit[0].add: unknown edge category 'neer'")
    assert "did you mean 'near'?" in error.message
    line = BASE.splitlines().index(next(x for x in BASE.splitlines() if "keep near" in x)) + 1
    assert error.line == line


def test_an_error_in_an_appended_entry_names_its_place_in_its_own_file(tmp_path):
    write(tmp_path, "base.yaml", BASE)
    own = write(tmp_path, "own.yaml", OWN.replace("v is lamp, add", "v is lmap, add"))
    with pytest.raises(SpecError) as caught:
        load_spec(own)
    error = caught.value
    # the merged list's third rule, its own file's second
    assert error.path == own and error.message.startswith("implicit[1].when: unknown category, kind or role 'lmap'")
    assert "did you mean 'lamp'?" in error.message
    text = OWN.replace("v is lamp, add", "v is lmap, add").splitlines()
    row = next(i for i, x in enumerate(text) if "lmap" in x)
    assert (error.line, error.column) == (row + 1, text[row].index("v is lmap") + 1)


def test_a_layout_error_in_the_base_is_the_base_files(tmp_path):
    base = write(tmp_path, "base.yaml", BASE.replace("walking: {clearance: 0.1}", "walking: {clearence: 0.1}"))
    with pytest.raises(SpecError) as caught:
        load_spec(write(tmp_path, "own.yaml", OWN))
    assert caught.value.path == base and "did you mean 'clearance'?" in caught.value.message


def test_a_missing_base_says_where_it_looked_and_what_is_there(tmp_path):
    write(tmp_path, "base.yaml", BASE)
    own = write(tmp_path, "own.yaml", OWN.replace("extends: base.yaml", "extends: bsae.yaml"))
    with pytest.raises(SpecError) as caught:
        load_spec(own)
    error = caught.value
    assert error.path == own and (error.line, error.column) == (4, 10)
    assert f"no such spec file 'bsae.yaml' (looked for {tmp_path / 'bsae.yaml'}" in error.message
    assert "did you mean 'base.yaml'?" in error.message


def test_a_base_that_is_not_a_regular_file_is_refused(tmp_path):
    os.mkfifo(tmp_path / "pipe.yaml")  # a read would block: the guarded reader refuses it unopened
    own = write(tmp_path, "own.yaml", OWN.replace("extends: base.yaml", "extends: pipe.yaml"))
    with pytest.raises(SpecError) as caught:
        load_spec(own)
    assert caught.value.path == own and "cannot read the spec 'pipe.yaml': not a regular file" in caught.value.message


def test_a_cycle_of_extends_is_an_error(tmp_path):
    write(tmp_path, "a.yaml", HEADER.format(venue="a") + "extends: b.yaml\n")
    b = write(tmp_path, "b.yaml", HEADER.format(venue="b") + "extends: sub/../a.yaml\n")
    with pytest.raises(SpecError) as caught:
        load_spec(tmp_path / "a.yaml")
    assert caught.value.path == b and caught.value.message == (
        f"extends: a cycle of extends: {tmp_path / 'a.yaml'} extends {tmp_path / 'b.yaml'} extends "
        f"{tmp_path / 'a.yaml'}")


def test_a_chain_of_bases(tmp_path):
    write(tmp_path, "base.yaml", BASE)
    write(tmp_path, "own.yaml", OWN)
    (tmp_path / "more").mkdir()
    third = write(tmp_path / "more", "third.yaml", HEADER.format(venue="third") +
                  "extends: ../own.yaml\nnodes:\n  plate: {kind: item, footprint: {circle: 0.12}}\n")
    spec = load_spec(third)
    assert list(spec.categories) == ["person", "desk", "cup", "lamp", "plate"] and spec.room_size == (8.0, 4.0)


def test_a_spec_without_extends_still_needs_nodes_and_edges(tmp_path):
    with pytest.raises(SpecError, match="missing key 'nodes'"):
        load_spec(write(tmp_path, "lone.yaml", HEADER.format(venue="lone")))
