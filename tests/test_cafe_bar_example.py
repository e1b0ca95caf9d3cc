"""The worked example of docs/spec-language.md: the café bar spec compiles, and two of its constraints
mean what the spec says (unit-tested on hand-placed instances with constraints.testing)."""

import math
import re
from pathlib import Path

import pytest

from app.cli import main
from constraints.testing import cost, costs, place
from dsl.signatures import ATTRIBUTES, FUNCTIONS

SPEC = "docs/examples/cafe-bar.yaml"
DOC = Path("docs/spec-language.md")


# -- constraint 1: "on the side of" the bar counter, narrowed by the side rules -----------------------


def test_customer_is_on_the_front_side_and_bartender_on_the_back():
    counter = place("bar counter")  # 0.6 m deep along x: the front side is the line x = +0.3
    customer = place("customer", 0.6, 0.0, facing=math.pi)  # 0.3 m in front, facing the counter
    bartender = place("bartender", -0.6, 0.0, facing=0.0)  # 0.3 m behind, facing the counter
    assert cost(SPEC, "on the side of", customer, counter) == 0.0
    assert cost(SPEC, "on the side of", bartender, counter) == 0.0


def test_customer_behind_the_counter_pays_eq6_for_the_distance_to_the_front():
    # behind the counter the customer is 0.3 m from its boundary but 0.9 m from its front side
    customer = place("customer", -0.6, 0.0, facing=math.pi)
    got = cost(SPEC, "on the side of", customer, place("bar counter"), template="position1")
    assert got == pytest.approx(1 - math.exp(0.4 - 0.9))  # Eq. 6 with D = 0.4, d = 0.9, λ = 1
    # the relaxation factor λ widens the target distance: λ D = 0.8
    assert cost(SPEC, "on the side of", customer, place("bar counter"), template="position1",
                lam=2.0) == pytest.approx(1 - math.exp(0.8 - 0.9))


@pytest.mark.parametrize("gap", [0.5, 0.8, 1.5, 3.0])
def test_on_the_side_of_grows_with_the_distance_beyond_D(gap):
    counter = place("bar counter")
    nearer = cost(SPEC, "on the side of", place("customer", 0.3 + gap, 0.0, facing=math.pi), counter)
    farther = cost(SPEC, "on the side of", place("customer", 0.3 + gap + 0.1, 0.0, facing=math.pi), counter)
    assert 0.0 < nearer < farther < 1.0


# -- constraint 2: "look at" turns the bartender's head (Eq. 7) ---------------------------------------


def test_look_at_is_zero_when_the_head_points_at_the_target():
    # body faces +x, head turned 90 degrees left; the head point is 0.05 m ahead of the body
    bartender = place("bartender", 0.0, 0.0, facing=0.0, head=math.pi / 2)
    assert cost(SPEC, "look at", bartender, place("customer", 0.05, 2.0)) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(("head", "expected"),
                         [(0.0, 0.5), (-math.pi / 2, 1.0), (math.pi / 4, (1 - math.sqrt(0.5)) / 2)])
def test_look_at_follows_eq7(head, expected):
    # the customer is straight left of the head point: s = cos(angle between head and target)
    bartender = place("bartender", 0.0, 0.0, facing=0.0, head=head)
    got = costs(SPEC, "look at", bartender, place("customer", 0.05, 2.0))
    assert got == {"orientation": pytest.approx(expected)}


# -- the document tells the truth about the code ---------------------------------------------------------


def _block_after(text: str, marker: str) -> str:
    start = text.index(marker)
    fence = text.index("```", start + len(marker))
    body_start = text.index("\n", fence) + 1
    return text[body_start:text.index("```", body_start)]


def test_doc_shows_the_real_compile_output(capsys):
    assert main(["compile", SPEC]) == 0
    shown = _block_after(DOC.read_text(encoding="utf-8"), "<!-- compile output -->")
    assert shown.splitlines()[0] == f"$ .venv/bin/snippet compile {SPEC}"
    assert shown.splitlines()[1:] == capsys.readouterr().out.splitlines()


def test_doc_quotes_the_grammar_verbatim():
    shown = _block_after(DOC.read_text(encoding="utf-8"), "<!-- grammar -->")
    assert shown == Path("dsl/expressions.lark").read_text(encoding="utf-8")


def _section(text: str, heading: str) -> str:
    start = text.index(f"\n{heading}\n")
    end = text.find("\n#", start + len(heading) + 2)
    return text[start:end]


def test_doc_lists_every_function_and_attribute():
    text = DOC.read_text(encoding="utf-8")
    listed_functions = set(re.findall(r"^\| `(\w+)\(", _section(text, "### Functions"), flags=re.MULTILINE))
    listed_attributes = set(re.findall(r"^\| `[uv]\.(\w+)", _section(text, "### Attributes of `u` and `v`"),
                                       flags=re.MULTILINE))
    assert listed_functions == set(FUNCTIONS)
    assert listed_attributes == set(ATTRIBUTES)


def test_doc_shows_the_real_error_of_a_broken_spec(tmp_path, monkeypatch, capsys):
    broken = Path(SPEC).read_text(encoding="utf-8").replace("u is staff and v is guest", "u is staf and v is guest")
    shown = _block_after(DOC.read_text(encoding="utf-8"), "<!-- broken compile output -->").splitlines()
    monkeypatch.chdir(tmp_path)
    Path("broken.yaml").write_text(broken, encoding="utf-8")
    assert main(["compile", "broken.yaml"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert shown[0] == '$ .venv/bin/snippet compile broken.yaml; echo "exit $?"' and shown[-1] == "exit 2"
    assert shown[1:-1] == captured.err.splitlines()
    assert "did you mean 'staff'?" in captured.err and "Traceback" not in captured.err


def test_readme_example_runs():
    readme = Path("README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## Write a spec for a new venue and unit-test its constraints"):]
    code = _block_after(section, "Test what a template means")
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)  # the README's own example, as a user would run it
    tests = [value for name, value in namespace.items() if name.startswith("test_")]
    assert len(tests) == 1
    tests[0]()
