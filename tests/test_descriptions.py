"""Description rules (dsl/descriptions.py): the defaults a spec gets, its own `descriptions:`, the errors in
them with file:line:col, and the compiler refusing a keyframe that breaks one."""

from __future__ import annotations

import pytest

from app.cli import main
from constraints.compiler import check_descriptions, compile_constraints
from constraints.errors import CompileError
from dsl.descriptions import DEFAULT_RULES, attachments, violations
from dsl.errors import SpecError
from dsl.spec import load_spec, parse_spec
from generator.metrics import keyframe_problems
from snippet.io import write_snippet
from snippet.model import KeyframeDescription as G
from snippet.model import Snippet
from tests.test_dsl_spec import MINI, check, place_of

RESTAURANT = load_spec("specs/restaurant.yaml")
KITCHEN = load_spec("specs/kitchen.yaml")


def with_rules(rules: str) -> str:
    return MINI.replace("implicit:\n", f"descriptions:\n{rules}implicit:\n", 1)


def broken_by(spec, nodes, edges):
    frame = G.build(nodes, edges)
    return [(v.rule.name, v.node, v.count) for v in violations(spec, frame, attachments(spec, [frame], 0))]


# -- which rules a spec has ---------------------------------------------------------------------------------------


def test_a_spec_gets_the_defaults_whose_statuses_and_anchors_it_has():
    names = [r.name for r in parse_spec(MINI).description_rules]
    # MINI has sit on (seat), hold (hand), walking; no sitting, no standing, nothing on a top
    assert names == ["walking is not seated", "one seat at a time", "at most two items in hand",
                     "held, or on or in one thing", "a sitter per seat"]
    assert [r.name for r in KITCHEN.description_rules if not r.path] == ["at most two items in hand",
                                                                          "held, or on or in one thing"]
    assert [r.name for r in KITCHEN.description_rules if r.path] == ["one food in a container",
                                                                      "a food fills its container"]
    assert {r.name for r in DEFAULT_RULES} >= {r.name for r in RESTAURANT.description_rules if not r.path}


def test_a_spec_replaces_switches_off_and_adds_rules():
    spec = parse_spec(with_rules("""\
  - {name: at most two items in hand, links: [hand], role: parent, at most: 1}
  - {name: one seat at a time, off: true}
  - {name: a walker sits nowhere and holds one thing, links: [sit on, hand], role: child, when: walking, at most: 1}
"""))
    rules = {r.name: r for r in spec.description_rules}
    assert "one seat at a time" not in rules
    assert rules["at most two items in hand"].most == 1 and rules["at most two items in hand"].path
    assert rules["a walker sits nowhere and holds one thing"].links == {"sit on", "hand"}
    cups = [("p", "person"), ("a", "cup"), ("b", "cup")]
    assert broken_by(spec, cups, [("p", "a", "hold")]) == []
    assert broken_by(spec, cups, [("p", "a", "hold"), ("p", "b", "hold")]) == [("at most two items in hand", "p", 2)]


def test_menus_stack_in_the_restaurant_plates_do_not():
    waiter = [("w", "waiter"), ("m1", "menu"), ("m2", "menu"), ("m3", "menu"), ("p1", "plate"), ("p2", "plate"),
              ("p3", "plate")]
    menus = [("w", m, "hold") for m in ("m1", "m2", "m3")]
    plates = [("w", p, "hold") for p in ("p1", "p2", "p3")]
    assert broken_by(RESTAURANT, waiter, menus) == []
    assert broken_by(RESTAURANT, waiter, plates) == [("at most two items in hand", "w", 3)]


def test_a_soup_fills_its_pot_but_onions_share_one():
    """The kitchen's `with: [food]` rule: a container that holds a food holds nothing else, ingredients
    included; without a food, any number of ingredients go in."""
    kitchen = KITCHEN
    nodes = [("p", "pot"), ("o1", "onion"), ("o2", "onion"), ("s", "soup")]
    assert broken_by(kitchen, nodes, [("o1", "p", "inside"), ("o2", "p", "inside")]) == []
    assert broken_by(kitchen, nodes, [("s", "p", "inside")]) == []
    assert broken_by(kitchen, nodes, [("o1", "p", "inside"), ("s", "p", "inside")]) == [
        ("a food fills its container", "p", 2)]


def test_a_sitter_needs_a_seat_and_two_links_to_one_parent_count_once():
    nodes = [("c", "customer"), ("s", "chair"), ("t", "table"), ("p", "plate")]
    assert broken_by(RESTAURANT, nodes, [("c", "c", "sitting")]) == [("sitting needs a seat", "c", 0)]
    assert broken_by(RESTAURANT, nodes, [("c", "c", "sitting"), ("c", "s", "sit on")]) == []
    assert broken_by(RESTAURANT, nodes, [("c", "c", "standing"), ("c", "s", "sit on")]) == [
        ("standing is not seated", "c", 1)]
    # a plate held and on the table at once: two things
    assert broken_by(RESTAURANT, nodes, [("c", "p", "hold"), ("p", "t", "above")]) == [
        ("held, or on or in one thing", "p", 2)]


# -- errors in a spec's rules ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("rule, message, needle", [
    ("  - {name: r, links: [elbow], at most: 1}\n",
     "descriptions[0].links[0]: 'elbow' is neither an anchor (seat, hand, top, position) nor an edge category "
     "with an attachment template; valid: 'hand', 'hold', 'position', 'seat', 'sit on', 'top'", "elbow"),
    ("  - {name: r, links: [top], at most: 1}\n",
     "descriptions[0].links[0]: no attachment template of this spec has the anchor 'top'; its anchors: hand, seat",
     "top]"),
    ("  - {name: r, links: [hand], when: runing, at most: 1}\n",
     "descriptions[0].when: 'when' names a status, and 'runing' is none; valid: 'walking'", "runing"),
    ("  - {name: r, links: [hand], at least: 3, at most: 1}\n",
     "descriptions[0].at most: 'at most' (1) is below 'at least' (3)", "1}"),
    ("  - {name: r, links: [hand], except: [mug], at most: 1}\n",
     "descriptions[0].except[0]: unknown category or role 'mug'; valid: 'character', 'cup', 'desk', 'furniture', "
     "'graspable', 'item', 'movable', 'object', 'person', 'seating', 'staff', 'stool'", "mug"),
    ("  - {name: r, links: [hand], with: [mug], at most: 1}\n",
     "descriptions[0].with[0]: unknown category or role 'mug'; valid: 'character', 'cup', 'desk', 'furniture', "
     "'graspable', 'item', 'movable', 'object', 'person', 'seating', 'staff', 'stool'", "mug"),
    ("  - {name: nobody flies, off: true}\n",
     "descriptions[0].name: 'off' switches off a default rule, and there is none named 'nobody flies'; valid: "
     "'a sitter per seat', 'at most two items in hand', 'held, or on or in one thing', 'one seat at a time', "
     "'sitting needs a seat', "
     "'standing is not seated', 'walking is not seated'", "nobody"),
])
def test_a_broken_rule_is_one_message_at_its_place(rule, message, needle):
    text = with_rules(rule)
    check(text, message, needle, after="descriptions:")


def test_a_rule_without_links_or_bounds_is_refused():
    for rule, expected in (("  - {name: r, at most: 1}\n", "names the 'links' it counts"),
                           ("  - {name: r, links: [hand]}\n", "gives 'at least', 'at most' or both")):
        with pytest.raises(SpecError) as info:
            parse_spec(with_rules(rule), "mini.yaml")
        assert expected in info.value.message
        assert (info.value.line, info.value.column) == place_of(with_rules(rule), "{name: r")


# -- who applies them ---------------------------------------------------------------------------------------------


def sitting_without_a_chair() -> Snippet:
    frames = (G.build([("c", "customer"), ("t", "table")], [("c", "c", "sitting"), ("c", "t", "look at")]),)
    return Snippet("take orders", "restaurant", frames)


def test_check_descriptions_refuses_a_keyframe_that_breaks_a_rule():
    keyframes = sitting_without_a_chair().keyframes
    compile_constraints(RESTAURANT, keyframes)  # the constraints compile: what animates a snippet needs no more
    with pytest.raises(CompileError) as info:
        check_descriptions(RESTAURANT, keyframes)
    assert str(info.value) == ("$.keyframes[0]: keyframe 1: 'c' (customer) is sitting but the child of no 'sit on' "
                               "link (at least 1; rule 'sitting needs a seat')")


def test_compile_and_instantiate_say_so_with_exit_2(tmp_path, capsys):
    path = tmp_path / "k.json"
    write_snippet(sitting_without_a_chair(), path)
    assert main(["compile", "specs/restaurant.yaml", "--keyframes", str(path)]) == 2
    assert "rule 'sitting needs a seat'" in capsys.readouterr().err
    assert main(["instantiate", str(path), "--spec", "specs/restaurant.yaml", "-o", str(tmp_path / "s.json"),
                 "--quiet"]) == 2
    assert "rule 'sitting needs a seat'" in capsys.readouterr().err and not (tmp_path / "s.json").exists()


def test_the_validity_metric_counts_broken_rules():
    frames = sitting_without_a_chair().keyframes
    assert keyframe_problems(RESTAURANT, frames, 0) == ["'customer' breaks the rule 'sitting needs a seat'"]


def test_compile_lists_the_rules(capsys):
    assert main(["compile", "specs/restaurant.yaml"]) == 0
    out = capsys.readouterr().out
    assert "description 'sitting needs a seat' (default): a 'sitting' node is the child of >= 1 seat link" in out
    assert "description 'at most two items in hand': every node is the parent of <= 2 hand links, except menu" in out
