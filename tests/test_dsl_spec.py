"""The checked spec: layout, names, types. Every error names the key path, the line and the column."""

import pytest

from dsl import ast
from dsl.errors import SpecError, did_you_mean
from dsl.spec import load_spec, parse_spec

MINI = """\
format: activity-snippets/spec
version: 1
venue: test
room: {size: [6.0, 4.0], center: desk}
nodes:
  person: {kind: character, roles: [staff]}
  desk:
    kind: furniture
    footprint: {box: [1.0, 0.6]}
    tops:
      top: {height: 0.75}
  stool:
    kind: furniture
    roles: [seating]
    footprint: {circle: 0.2}
    seat: {height: 0.45}
  cup: {kind: item, footprint: {circle: 0.05}}
edges:
  near:
    reverse: near of
    templates:
      - kind: position
        D: 0.5
        d: dist(u.position, v.position)
  look at:
    reverse: looked at by
    when: u is character
    templates:
      - kind: orientation
        s: dot(u.head_forward, dir(u.head, v.position))
  sit on:
    reverse: sat on by
    when: u is character and v is seating
    templates:
      - {kind: attachment, parent: v, anchor: seat}
  hold:
    reverse: held by
    when: u is character and v is item
    templates:
      - {kind: attachment, parent: u, anchor: hand}
  walking: {self: true}
rules:
  surfaces:
    - {when: u is item, on: [desk]}
implicit:
  - name: put down
    when: u is character and had(hold) and not has(hold)
    add: near
"""


def place_of(text: str, needle: str, after: str = "") -> tuple[int, int]:
    """1-based line and column of the first ``needle`` at or after the first ``after``."""
    index = text.index(needle, text.index(after) if after else 0)
    return text.count("\n", 0, index) + 1, index - (text.rfind("\n", 0, index) + 1) + 1


def broken(old: str, new: str) -> str:
    assert MINI.count(old) == 1, old
    return MINI.replace(old, new)


def check(text: str, message: str, needle: str, after: str = "") -> SpecError:
    """The spec fails with exactly ``message`` at the place of ``needle``, with the line and a caret."""
    with pytest.raises(SpecError) as info:
        parse_spec(text, "mini.yaml")
    e = info.value
    assert e.message == message
    line, column = place_of(text, needle, after)
    assert (e.path, e.line, e.column) == ("mini.yaml", line, column)
    head, shown, caret = str(e).splitlines()
    assert head == f"mini.yaml:{line}:{column}: {message}"
    assert shown == "    " + text.splitlines()[line - 1]
    assert caret == "    " + " " * (column - 1) + "^"
    return e


def test_the_mini_spec_is_valid():
    spec = parse_spec(MINI, "mini.yaml")
    assert set(spec.categories) == {"person", "desk", "stool", "cup"}
    assert spec.edges["near"].reverse == "near of" and spec.edges["walking"].is_self
    assert spec.center == "desk" and spec.room_size == (6.0, 4.0)
    assert spec.categories["stool"].labels == {"stool", "object", "furniture", "seating"}


# -- names --------------------------------------------------------------------------------------------------


def test_unknown_kind():
    text = broken("kind: furniture\n    footprint: {box", "kind: furnture\n    footprint: {box")
    check(text, "nodes.desk.kind: 'furnture' is not allowed; did you mean 'furniture'?", "furnture")


def test_unknown_category_in_a_condition():
    text = broken("when: u is character\n", "when: u is charcter\n")
    check(text, "edges.look at.when: unknown category, kind or role 'charcter'; did you mean 'character'?",
          "u is charcter")


def test_unknown_quoted_category_in_a_condition():
    text = broken("when: u is character and v is seating", "when: u is character and v is 'seatng'")
    check(text, "edges.sit on.when: unknown category, kind or role 'seatng'; did you mean 'seating'?",
          "v is 'seatng'")


def test_unknown_category_as_the_room_centre():
    check(broken("center: desk", "center: dsk"), "room.center: unknown node category 'dsk'; did you mean 'desk'?",
          "dsk")


def test_the_room_centre_must_be_furniture():
    check(broken("center: desk", "center: cup"), "room.center: the centre 'cup' must be furniture", "cup}")


def test_unknown_category_in_a_surface_rule():
    check(broken("on: [desk]", "on: [dsk]"), "rules.surfaces[0].on[0]: unknown category or role 'dsk'; did you "
          "mean 'desk'?", "dsk")


def test_surface_rule_on_something_without_a_top():
    check(broken("on: [desk]", "on: [stool]"), "rules.surfaces[0].on[0]: no 'stool' has a top surface", "stool]")


def test_unknown_category_in_a_side_rule():
    text = broken("rules:\n", "rules:\n  sides:\n    - {when: v is dsk, side: front}\n")
    check(text, "rules.sides[0].when: unknown category, kind or role 'dsk'; did you mean 'desk'?", "v is dsk")


@pytest.mark.parametrize("test", ["had", "has", "will"])
def test_unknown_edge_category_in_an_edge_test(test):
    text = broken("had(hold)", f"{test}(hols)")
    check(text, "implicit[0].when: unknown edge category 'hols'; did you mean 'hold'?", f"{test}(hols)")


def test_a_status_in_an_edge_test_is_u_s_own():
    """``has(walking)`` in a condition: u walks in that keyframe (its self edge), not an edge u -> v."""
    from constraints.compiler import compile_constraints
    from snippet.model import Edge, KeyframeDescription
    spec = load_spec("specs/kitchen.yaml")
    frame = KeyframeDescription.build([("chef-1", "chef"), ("onion-2", "onion"), ("counter-3", "counter")],
                                      [Edge("chef-1", "onion-2", frozenset({"hold"}))])
    for status, added in (("standing", True), ("walking", False)):
        after = KeyframeDescription.build([("chef-1", "chef"), ("onion-2", "onion"), ("counter-3", "counter")],
                                          [Edge("chef-1", "chef-1", frozenset({status})),
                                           Edge("onion-2", "counter-3", frozenset({"above"}))])
        compiled = compile_constraints(spec, [frame, after])
        contact = [c for c in compiled.constraints if c.frame == 1 and c.edge == "in contact with"]
        assert bool(contact) == added, status


def test_an_edge_to_anyone_in_an_edge_test():
    """``has(on the side of, any)``: u is on the side of some node, whichever; the kitchen's "just put down"
    asks no contact of a chef who stands at another fixture in that keyframe."""
    from constraints.compiler import compile_constraints
    from snippet.model import Edge, KeyframeDescription
    spec = load_spec("specs/kitchen.yaml")
    nodes = [("chef-1", "chef"), ("onion-2", "onion"), ("pot-3", "pot"), ("onion-dispenser-4", "onion dispenser")]
    before = KeyframeDescription.build(nodes, [Edge("chef-1", "onion-2", frozenset({"hold"}))])
    for at, added in ((None, True), ("onion-dispenser-4", False)):
        edges = [Edge("chef-1", "chef-1", frozenset({"standing"})), Edge("onion-2", "pot-3", frozenset({"inside"}))]
        if at:
            edges.append(Edge("chef-1", at, frozenset({"on the side of"})))
        compiled = compile_constraints(spec, [before, KeyframeDescription.build(nodes, edges)])
        contact = [c for c in compiled.constraints if c.frame == 1 and c.edge == "in contact with"]
        assert bool(contact) == added, at
    assert ast.unparse(spec.implicit[0].when).endswith('not has("on the side of", any)')


@pytest.mark.parametrize("wrong, message", [
    ("has(hold, anyone)", "has() takes an edge category and, optionally, 'any' (an edge from u to any node) or "
                          "'others' (an edge from any node but u to v), not 'anyone'"),
    ("has(walking, any)", "'walking' is a status (self) category: has(walking) already tests u's own")])
def test_a_wrong_second_argument_in_an_edge_test(wrong, message):
    check(broken("had(hold)", wrong), f"implicit[0].when: {message}", wrong)


def test_an_unknown_status_in_an_edge_test():
    check(broken("had(hold)", "had(walkin)"), "implicit[0].when: unknown edge category 'walkin'; did you mean "
          "'walking'?", "had(walkin)")


def test_unknown_edge_test():
    e = check(broken("had(hold)", "hadd(hold)"), "implicit[0].when: unknown test 'hadd'; did you mean 'had'? (had, "
              "has, will test an edge u -> v, or a status of u, in the previous, current, next keyframe)", "hadd")
    assert "did you mean 'had'" in str(e)


def test_unknown_edge_category_added_by_an_implicit_rule():
    check(broken("add: near", "add: neer"), "implicit[0].add: unknown edge category 'neer'; did you mean 'near'?",
          "neer")


def test_conditions_test_u_or_v():
    check(broken("when: u is character\n", "when: w is character\n"),
          "edges.look at.when: conditions test 'u' or 'v', not 'w'", "w is character")


# -- expressions --------------------------------------------------------------------------------------------


def test_unknown_attribute():
    check(broken("d: dist(u.position, v.position)", "d: dist(u.positon, v.position)"),
          "edges.near.templates[0].d: unknown attribute 'positon'; did you mean 'position'?", "u.positon")


def test_unknown_function():
    check(broken("d: dist(u.position, v.position)", "d: dis(u.position, v.position)"),
          "edges.near.templates[0].d: unknown function 'dis'; did you mean 'dist' or 'dist3' or 'dir'?", "dis(")


def test_unknown_name():
    check(broken("d: dist(u.position, v.position)", "d: dist(u.position, v.position) * tau"),
          "edges.near.templates[0].d: unknown name 'tau'; valid: 'east_wall', 'north_wall', 'pi', 'room', "
          "'south_wall', 'u', 'v', 'walls', 'west_wall'", "tau")


def test_wrong_argument_types():
    check(broken("s: dot(u.head_forward,", "s: dot(u.position,"),
          "edges.look at.templates[0].s: dot(point, vector) does not fit; use dot(vector, vector)", "dot(u.position")


def test_wrong_number_of_arguments():
    check(broken("d: dist(u.position, v.position)", "d: dist(u.position)"),
          "edges.near.templates[0].d: dist(point) does not fit; use dist(point, point) | dist(point, shape) | "
          "dist(shape, shape)", "dist(")


def test_an_expression_of_the_wrong_type():
    check(broken("d: dist(u.position, v.position)", "d: u.position"),
          "edges.near.templates[0].d: this expression gives a point, but a scalar is needed here", "u.position\n")


def test_an_instance_is_not_a_value():
    check(broken("d: dist(u.position, v.position)", "d: dist(u, v.position)"),
          "edges.near.templates[0].d: 'u' is an instance: use one of its attributes, such as u.position", "u, v")


def test_an_operator_on_the_wrong_types():
    check(broken("d: dist(u.position, v.position)", "d: u.position * v.position"),
          "edges.near.templates[0].d: cannot compute point * point", "u.position *")


def test_an_attribute_the_category_lacks():
    # look at applies to every character u and any v; a desk has no head
    check(broken("dir(u.head, v.position)", "dir(u.head, v.head)"),
          "edges.look at.templates[0].s: v may be a 'desk', which has no head: narrow the template's 'when' or "
          "declare it", "v.head")


def test_a_side_the_category_lacks():
    text = broken("d: dist(u.position, v.position)", "d: dist(u.position, v.side(frnt))\n        when: v is desk")
    check(text, "edges.near.templates[0].d: 'desk' has no side 'frnt'; did you mean 'front'?", "v.side(frnt)")


def test_d_must_not_depend_on_poses():
    check(broken("D: 0.5", "D: dist(u.position, v.position)"),
          "edges.near.templates[0].D: D must not depend on poses: u.position moves; use numbers, radius and height",
          "u.position, v.position)", after="D: dist")


def test_a_static_d_expression_is_allowed():
    spec = parse_spec(broken("D: 0.5", "D: u.radius + v.radius"), "mini.yaml")
    assert ast.unparse(spec.edges["near"].templates[0].D_expr) == "u.radius + v.radius"


def test_a_negative_d():
    check(broken("D: 0.5", "D: -0.5"), "edges.near.templates[0].D: the target distance D must be >= 0, not -0.5",
          "-0.5")


def test_a_condition_where_a_value_is_needed():
    # the expression grammar has no comparison: the error is a parse error at the operator
    e = check(broken("d: dist(u.position, v.position)", "d: u.radius > 1"),
              "edges.near.templates[0].d: unexpected character '>' in expression 'u.radius > 1'; expected "
              "'(', ')', '*', '+', ',', '-', '.', '/', '^'", ">")
    assert "expected" in e.message


# -- edge categories ----------------------------------------------------------------------------------------


def test_missing_reverse():
    check(broken("    reverse: near of\n", ""),
          "edges.near: missing key 'reverse': an interaction category needs the name of its reverse category "
          "(used for message passing), or 'self: true' for a status", "near:")


def test_reverse_that_is_an_edge_category():
    check(broken("reverse: near of", "reverse: hold"), "edges.near.reverse: reverse name 'hold' is already an edge "
          "category", "hold", after="reverse: hold")


def test_reverse_shared_by_two_categories():
    check(broken("reverse: held by", "reverse: near of"), "edges.hold.reverse: reverse name 'near of' is also the "
          "reverse of 'near' (f_ia must be a bijection)", "near of", after="  hold:")


def test_a_status_with_templates():
    text = broken("walking: {self: true}",
                  "walking:\n    self: true\n    templates:\n      - {kind: position, D: 1, d: 'dist(u.position, "
                  "v.position)'}")
    check(text, "edges.walking.templates: self (status) edges drive animation labels and take no constraint "
          "templates (section 6.1)", "- {kind: position, D: 1")


def test_a_status_with_a_reverse():
    check(broken("walking: {self: true}", "walking: {self: true, reverse: walked}"),
          "edges.walking.reverse: a self (status) category has no reverse", "walked")


def test_two_templates_with_one_name():
    text = broken("        d: dist(u.position, v.position)\n",
                  "        d: dist(u.position, v.position)\n        name: close\n"
                  "      - {kind: position, name: close, D: 1, d: 'dist(u.position, v.position)'}\n")
    check(text, "edges.near.templates[1].name: two templates named 'close'", "close, D: 1")


def test_default_template_names_number_repeated_kinds():
    text = broken("        d: dist(u.position, v.position)\n", "        d: dist(u.position, v.position)\n"
                  "      - {kind: position, D: 1, d: 'dist(u.position, v.position)'}\n")
    spec = parse_spec(text)
    assert [t.name for t in spec.edges["near"].templates] == ["position1", "position2"]
    assert [t.name for t in spec.edges["look at"].templates] == ["orientation"]


# -- rules --------------------------------------------------------------------------------------------------


def test_a_side_rule_on_a_category_without_that_side():
    # a stool is round: the rule may match u -> stool, and a stool has no side 'front'
    text = broken("rules:\n", "rules:\n  sides:\n    - {when: v is furniture, side: front}\n")
    check(text, "rules.sides[0].side: the rule applies to 'person' -> 'stool' but 'stool' has no side 'front'; "
          "it has no sides", "front}")


def test_a_side_rule_with_a_misspelt_side():
    text = broken("rules:\n", "rules:\n  sides:\n    - {when: v is desk, side: fron}\n")
    check(text, "rules.sides[0].side: the rule applies to 'person' -> 'desk' but 'desk' has no side 'fron'; "
          "did you mean 'front'?", "fron}")


def test_a_side_rule_naming_a_status():
    text = broken("rules:\n", "rules:\n  sides:\n    - {edges: [walking], when: v is desk, side: front}\n")
    check(text, "rules.sides[0].edges[0]: 'walking' is a status (self) category; an interaction category is "
          "needed", "walking]")


def test_a_region_rule_on_a_category_without_that_point():
    text = broken("rules:\n", "rules:\n  regions:\n    - {when: v is furniture, point: head}\n")
    check(text, "rules.regions[0].point: the rule applies to 'person' -> 'desk' but 'desk' has no head", "head}")


def test_attachment_whose_parent_lacks_the_anchor():
    check(broken("when: u is character and v is seating", "when: u is character"),
          "edges.sit on.templates[0].anchor: 'sit on' may connect 'person' -> 'person', but the parent 'person' has "
          "no seat; narrow the edge's or the template's 'when', or give 'person' a seat", "seat}")


def test_free_applies_to_tops_only():
    check(broken("{kind: attachment, parent: u, anchor: hand}", "{kind: attachment, parent: u, anchor: hand, "
                 "free: true}"),
          "edges.hold.templates[0].free: 'free' applies to anchor: top (the child slides on the surface)", "true}",
          after="anchor: hand")


def test_a_template_key_of_another_kind():
    check(broken("        D: 0.5\n", "        D: 0.5\n        s: dot(u.forward, v.forward)\n"),
          "edges.near.templates[0].s: a position template takes no 's'", "s: dot(u.forward")


# -- geometry -----------------------------------------------------------------------------------------------


def test_a_polygon_without_area():
    check(broken("footprint: {circle: 0.2}", "footprint: {polygon: [[0, 0], [1, 1], [2, 2]]}"),
          "nodes.stool.footprint.polygon: the polygon has no area", "[[0, 0]")


def test_a_footprint_with_two_shapes():
    check(broken("footprint: {circle: 0.2}", "footprint: {circle: 0.2, box: [1, 1]}"),
          "nodes.stool.footprint: a footprint is exactly one of: box: [x, y], circle: r, polygon: [[x, y], ...]",
          "{circle: 0.2, box")


def test_an_object_needs_a_footprint():
    check(broken("  cup: {kind: item, footprint: {circle: 0.05}}", "  cup: {kind: item}"),
          "nodes.cup: missing key 'footprint' (objects need one: box, circle or polygon)", "{kind: item}")


def test_a_band_upside_down():
    text = broken("      top: {height: 0.75}\n", "      top: {height: 0.75}\n    bands: [{from: 0.7, to: 0.2}]\n")
    check(text, "nodes.desk.bands[0].to: a band ends above where it starts: from 0.7 to 0.2", "0.2}")


def test_a_character_has_no_tops():
    # furniture and items have them (a table, a tray: docs/spec-language.md "Tops on items"); a person does not
    check(broken("  person: {kind: character, roles: [staff]}",
                 "  person: {kind: character, roles: [staff], tops: {head: {height: 1.7}}}"),
          "nodes.person.tops: a character has no top surfaces: furniture and items have them", "{head")
    spec = parse_spec(broken("  cup: {kind: item, footprint: {circle: 0.05}}",
                             "  cup: {kind: item, footprint: {circle: 0.05}, tops: {rim: {height: 0.1}}}"), "t.yaml")
    assert spec.categories["cup"].tops["rim"].height == 0.1


def test_only_characters_have_heads():
    check(broken("seat: {height: 0.45}", "seat: {height: 0.45}\n    head: {height: 1}"),
          "nodes.stool.head: only characters have a head and hands", "{height: 1}")


# -- layout: unknown and missing keys, wrong types ----------------------------------------------------------


@pytest.mark.parametrize("old, new, message, needle", [
    ("edges:\n", "edgs: {}\nedges:\n", "edgs: unknown key 'edgs'; did you mean 'edges'?", "edgs"),
    ("footprint: {box: [1.0, 0.6]}", "footprnt: {box: [1.0, 0.6]}",
     "nodes.desk.footprnt: unknown key 'footprnt'; did you mean 'footprint'?", "footprnt"),
    ("        D: 0.5\n", "        D: 0.5\n        wieght: 2\n",
     "edges.near.templates[0].wieght: unknown key 'wieght'; did you mean 'weight'?", "wieght"),
    ("seat: {height: 0.45}", "seat: {height: 0.45, hieght: 1}",
     "nodes.stool.seat.hieght: unknown key 'hieght'; did you mean 'height'?", "hieght"),
    ("room: {size", "room: {centre: desk, size", "room.centre: unknown key 'centre'; did you mean 'center'?",
     "centre"),
    ("rules:\n", "rules:\n  side: []\n", "rules.side: unknown key 'side'; did you mean 'sides'?", "side:"),
    ("    reverse: near of\n", "    reverse: near of\n    wen: u is character\n",
     "edges.near.wen: unknown key 'wen'; did you mean 'when'?", "wen"),
    ("  - name: put down\n", "  - name: put down\n    ad: near\n",
     "implicit[0].ad: unknown key 'ad'; did you mean 'add'?", "ad:"),
    ("      top: {height: 0.75}", "      top: {height: 0.75, ofset: [0, 0]}",
     "nodes.desk.tops.top.ofset: unknown key 'ofset'; did you mean 'offset'?", "ofset"),
])
def test_unknown_keys(old, new, message, needle):
    check(broken(old, new), message, needle)


@pytest.mark.parametrize("old, new, message, needle", [
    ("        d: dist(u.position, v.position)\n", "",
     "edges.near.templates[0]: missing key 'd': a position template needs D, d", "kind: position"),
    ("        s: dot(u.head_forward, dir(u.head, v.position))\n", "",
     "edges.look at.templates[0]: missing key 's': an orientation template needs s", "kind: orientation"),
    ("{kind: attachment, parent: v, anchor: seat}", "{kind: attachment, parent: v}",
     "edges.sit on.templates[0]: missing key 'anchor': an attachment template needs parent, anchor", "{kind: att"),
    ("    add: near\n", "", "implicit[0]: missing key 'add'", "name: put down"),
    ("  person: {kind: character, roles: [staff]}", "  person: {roles: [staff]}",
     "nodes.person: missing key 'kind'", "person:"),
    ("venue: test\n", "", "missing key 'venue'", "format"),
    ("    - {when: u is item, on: [desk]}", "    - {on: [desk]}", "rules.surfaces[0]: missing key 'when'", "{on"),
])
def test_missing_required_keys(old, new, message, needle):
    check(broken(old, new), message, needle)


@pytest.mark.parametrize("old, new, message, needle", [
    ("D: 0.5", "D: [0.5]", "edges.near.templates[0].D: expected a number or string, got a list", "[0.5]"),
    ("D: 0.5", "D: true", "edges.near.templates[0].D: expected a number or string, got true/false", "true"),
    ("venue: test", "venue: 3", "venue: expected a string, got a number", "3"),
    ("footprint: {circle: 0.2}", "footprint: {circle: big}",
     "nodes.stool.footprint.circle: expected a number, got text", "big"),
    ("roles: [staff]", "roles: staff", "nodes.person.roles: expected an array, got text", "staff"),
    ("walking: {self: true}", "walking: {self: yes please}",
     "edges.walking.self: expected a boolean, got text", "yes please"),
    ("version: 1", "version: 2", "version: must be 1, not 2", "2"),
    ("format: activity-snippets/spec", "format: activity-snippets/snippet",
     "format: must be 'activity-snippets/spec', not 'activity-snippets/snippet'", "activity-snippets/snippet"),
    ("d: dist(u.position, v.position)", "d: 3", "edges.near.templates[0].d: expected a string, got a number", "3\n"),
    ("parent: v, anchor: seat", "parent: w, anchor: seat",
     "edges.sit on.templates[0].parent: 'w' is not allowed; valid: 'u', 'v'", "w, anchor"),
])
def test_wrong_types(old, new, message, needle):
    check(broken(old, new), message, needle, after=new.split(":")[0] if ":" in new else "")


# -- YAML itself --------------------------------------------------------------------------------------------


def test_a_duplicate_key():
    check(broken("  cup: {kind: item", "  cup: {kind: item, kind: item"), "nodes.cup.kind: duplicate key 'kind'",
          "kind: item, footprint")


def test_a_duplicate_category():
    text = broken("  cup: {kind: item, footprint: {circle: 0.05}}\n",
                  "  cup: {kind: item, footprint: {circle: 0.05}}\n  desk: {kind: item, footprint: {circle: 0.05}}\n")
    check(text, "nodes.desk: duplicate key 'desk'", "desk: {kind: item")


def test_an_unclosed_bracket():
    check(broken("venue: test", "venue: [test"), "invalid YAML: expected ',' or ']', but got ':'", ": {size")


def test_a_bad_indentation():
    check(broken("venue: test", "venue: test\n  bad: indent"), "invalid YAML: a ':' where no key may start: a line "
          "indented deeper than the one above continues that line's value, so line this key up with the keys above "
          "it (or end the line above with ':' to nest it); a value that holds ': ' needs quotes", ": indent")


def test_a_key_indented_one_space_too_far_names_the_column_of_its_siblings():
    cup = "cup: {kind: item, footprint: {circle: 0.05}}\n"
    text = broken("  " + cup, "   " + cup)
    with pytest.raises(SpecError) as info:
        parse_spec(text, "mini.yaml")
    e = info.value
    assert (e.line, e.column) == place_of(text, "cup: {kind")
    assert e.message.startswith("invalid YAML: bad indentation: this line starts at column 4, but the entries of the "
                                "mapping it is in (from line ")
    assert e.message.endswith(") start at column 3; YAML counts the spaces: line it up with them, or indent it "
                              "under a key that ends with ':'")


def test_a_tab_where_yaml_forbids_one():
    text = broken("    templates:\n      - kind: position", "    templates:\n\t- kind: position")
    with pytest.raises(SpecError) as info:
        parse_spec(text, "mini.yaml")
    e = info.value
    assert e.message == "invalid YAML: a tab: YAML indents with spaces only, never tabs"
    assert (e.line, e.column) == place_of(text, "\t")
    assert str(e).splitlines()[1:] == ["     - kind: position", "    ^"]  # the tab is shown as one space


def test_a_value_left_empty():
    text = broken("walking: {self: true}", "walking:")
    with pytest.raises(SpecError) as info:
        parse_spec(text, "mini.yaml")
    line, column = place_of(text, "walking:")
    assert info.value.message == "edges.walking: expected an object, got nothing"
    assert (info.value.line, info.value.column) == (line, column + len("walking:"))


def test_a_control_character():
    with pytest.raises(SpecError) as info:
        parse_spec(broken("venue: test", "venue: te\x07st"), "mini.yaml")
    assert info.value.message == "invalid YAML: the character '\\x07' (U+0007) is not allowed"
    assert (info.value.line, info.value.column) == place_of(broken("venue: test", "venue: te\x07st"), "\x07")


def test_a_python_tag_is_not_constructed():
    check(broken("venue: test", "venue: !!python/name:os.system ''"),
          "invalid YAML value: could not determine a constructor for the tag 'tag:yaml.org,2002:python/name:os.system'",
          "!!python")
    # tags on collections are not constructed either: the value stays plain data
    check(broken("venue: test", "venue: !!python/object/apply:os.system [echo]"),
          "venue: expected a string, got a list", "!!python")


def test_an_alias_that_contains_itself():
    check(broken("roles: [staff]", "roles: &r [staff, *r]"), "an alias refers to a value that contains it", "&r")


def test_aliases_that_explode():
    laughs = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 10)}]\n" for i in range(6))
    with pytest.raises(SpecError, match="more than 200000 values"):
        parse_spec(laughs, "mini.yaml")


def test_numbers_too_large_or_not_finite():
    check(broken("D: 0.5", "D: 1" + "0" * 400), "the number 10000000000000000000... is too large", "1000")
    check(broken("D: 0.5", "D: .inf"), "'.inf': numbers must be finite", ".inf")
    check(broken("D: 0.5", "D: .nan"), "'.nan': numbers must be finite", ".nan")


def test_yes_and_on_keys_stay_names():
    spec = parse_spec(broken("  walking: {self: true}", "  walking: {self: true}\n  on: {self: true}"))
    assert "on" in spec.edges


def test_an_empty_file(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text("")
    with pytest.raises(SpecError) as info:
        load_spec(path)
    assert info.value.message == "missing key 'format'" and info.value.path == str(path)


def test_a_file_that_is_not_a_mapping():
    with pytest.raises(SpecError) as info:
        parse_spec("- a\n- b\n", "list.yaml")
    assert info.value.message == "expected an object, got a list" and (info.value.line, info.value.column) == (1, 1)


def test_missing_and_unreadable_spec_files(tmp_path):
    with pytest.raises(SpecError, match=r": no such spec file$"):
        load_spec(tmp_path / "nothing.yaml")
    with pytest.raises(SpecError, match="cannot read the spec"):
        load_spec(tmp_path)


# -- semantics the compiler relies on -----------------------------------------------------------------------


def test_three_valued_conditions():
    spec = parse_spec(MINI)
    person, desk = spec.categories["person"], spec.categories["desk"]
    unknown = parse_spec(MINI).implicit[0].when  # u is character and had(hold) and not has(hold)
    assert spec.condition(unknown, person, desk) is None
    assert spec.condition(unknown, desk, person) is False  # u is not a character: known without edges
    assert spec.condition(unknown, person, desk, lambda when, c: when == "had") is True
    assert spec.condition(unknown, person, desk, lambda when, c: True) is False


def test_pairs_follow_the_edge_and_template_conditions():
    spec = parse_spec(MINI)
    pairs = {(u.name, v.name) for u, v in spec.pairs(spec.edges["sit on"])}
    assert pairs == {("person", "stool")}
    assert len(list(spec.pairs(spec.edges["near"]))) == 16


def test_side_rules_bind_the_boundary_to_a_side():
    text = broken("        d: dist(u.position, v.position)\n",
                  "        d: dist(u.position, nearest(v.boundary, u.position))\n        when: v is desk\n")
    text = text.replace("rules:\n", "rules:\n  sides:\n    - {edges: [near], when: u is staff and v is desk, "
                        "side: back}\n")
    spec = parse_spec(text)
    template = spec.edges["near"].templates[0]
    person, desk, cup = (spec.categories[n] for n in ("person", "desk", "cup"))
    d, _ = spec.bind(template, person, desk)
    assert ast.unparse(d) == "dist(u.position, nearest(v.side(back), u.position))"
    d, _ = spec.bind(template, cup, desk)  # a cup is not staff: the rule does not apply
    assert ast.unparse(d) == "dist(u.position, nearest(v.boundary, u.position))"


def test_did_you_mean_lists_choices_when_nothing_is_close():
    assert did_you_mean("zzz", ["a", "b"]) == "valid: 'a', 'b'"
    assert did_you_mean("zzz", [str(i) for i in range(20)]).endswith(", ...")


def test_shipped_specs_load():
    spec = load_spec("specs/restaurant.yaml")
    assert spec.venue == "restaurant" and spec.center == "table"
    assert {"look at", "hold", "sit on", "walking"} <= set(spec.edges)


def test_a_division_by_a_constant_zero():
    check(broken("d: dist(u.position, v.position)", "d: dist(u.position, v.position) / (u.radius - u.radius)"),
          "edges.near.templates[0].d: division by zero for 'person' -> 'person': u.radius - u.radius is always 0",
          "u.radius - u.radius")
    check(broken("D: 0.5", "D: 1 / 0"), "edges.near.templates[0].D: division by zero for 'person' -> 'person'", "0\n")
