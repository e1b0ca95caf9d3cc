"""Edge-category domains (`when` on an edge) bind implicit rules and statuses too."""

import pytest

from constraints.compiler import compile_constraints
from constraints.errors import CompileError
from constraints.testing import cost, place
from dsl.errors import SpecError
from dsl.spec import load_spec, parse_spec
from snippet.model import KeyframeDescription

BASE = open("specs/restaurant.yaml", encoding="utf-8").read()


def test_an_implicit_rule_may_not_add_an_edge_its_category_forbids():
    text = BASE.replace("""  in contact with:
    reverse: contacted by
""", """  in contact with:
    reverse: contacted by
    when: v is item
""").replace("    when: u is character and had(hold) and not has(hold)\n",
             "    when: had(hold) and not has(hold)\n")
    with pytest.raises(SpecError) as caught:
        parse_spec(text, "r.yaml")
    error = caught.value
    assert "the rule may add 'in contact with' from 'customer' to 'customer'" in error.message
    assert "narrow the rule's 'when'" in error.message
    line = next(n for n, t in enumerate(text.splitlines(), 1) if t == "    when: had(hold) and not has(hold)")
    assert error.line == line and error.column == len("    when: ") + 1


def test_a_status_outside_its_domain_is_a_compile_error():
    text = BASE.replace("  sitting: {self: true}", "  sitting: {self: true, when: u is character}")
    spec = parse_spec(text, "r.yaml")
    ok = KeyframeDescription.build([("a", "customer")], [("a", "a", "sitting")])
    assert compile_constraints(spec, [ok]).constraints == []
    bad = KeyframeDescription.build([("p", "plate")], [("p", "p", "sitting")])
    with pytest.raises(CompileError, match="the status 'sitting' does not apply to a 'plate'"):
        compile_constraints(spec, [bad])


def test_cost_of_an_attachment_only_edge_is_refused():
    spec = load_spec("specs/restaurant.yaml")
    with pytest.raises(ValueError, match="only attachment templates"):
        cost(spec, "hold", place("waiter"), place("plate"))
