"""Fuzzing the spec language: whatever the text, the result is a checked spec or one SpecError with a place.

Random text, YAML-like noise, mutated shipped specs (lines deleted, duplicated, swapped, characters
changed, values replaced by other types, the file truncated) and random expressions. Never another
exception: a crash is a bug with a test.
"""

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from constraints.compiler import compile_constraints
from dsl import ast
from dsl.errors import SpecError
from dsl.parser import parse_condition, parse_expression
from dsl.spec import parse_spec
from snippet.model import Edge, KeyframeDescription, Node

SPECS = sorted(Path("specs").glob("*.yaml"))
TEXTS = {path.name: path.read_text(encoding="utf-8") for path in SPECS}
FUZZ = settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def lines_of(text: str) -> int:
    """How many lines YAML sees (it breaks lines at \\r, \\n, \\r\\n, NEL and the Unicode separators)."""
    return len(re.split("\r\n|[\n\r\x85\u2028\u2029]", text))


def parses_or_fails_cleanly(text: str, path: str = "fuzz.yaml"):
    """Parse ``text``; a failure must be a SpecError that says where, or one clear file-level message."""
    try:
        return parse_spec(text, path)
    except SpecError as error:
        assert error.path == path
        assert error.message.strip()
        rendered = str(error)
        assert rendered.startswith(path + ":")
        if error.line:
            assert 1 <= error.line <= lines_of(text) + 1, (error.line, rendered)
            assert error.column >= 1, rendered
        else:  # only problems of the whole file have no line
            assert error.message.startswith("invalid YAML"), rendered
        return None


# -- random text --------------------------------------------------------------------------------------------

YAML_BITS = st.sampled_from([
    "\n", " ", "  ", ":", ": ", "- ", "[", "]", "{", "}", ",", "#", "'", '"', "|", ">", "&a ", "*a", "!!str ", "? ",
    "---\n", "...\n", "%YAML 1.1\n", "\t", "format", "version", "venue", "nodes", "edges", "kind", "character",
    "furniture", "item", "templates", "position", "orientation", "attachment", "D", "d", "s", "when", "reverse",
    "self", "true", "1", "0.5", "-1", "null", "~", "u is character", "dist(u.position, v.position)", "rules",
    "sides", "implicit", "add", "footprint", "box", "circle", "polygon", "room", "center", "\x00", "\u2028", "é",
])


@FUZZ
@given(st.text(max_size=300))
def test_random_text(text):
    parses_or_fails_cleanly(text)


@FUZZ
@given(st.lists(YAML_BITS, max_size=80).map("".join))
def test_yaml_like_noise(text):
    parses_or_fails_cleanly(text)


@FUZZ
@given(st.sampled_from(sorted(TEXTS)), st.lists(YAML_BITS, max_size=30).map("".join))
def test_noise_appended_to_a_spec(name, noise):
    parses_or_fails_cleanly(TEXTS[name] + noise)


# -- mutated shipped specs ----------------------------------------------------------------------------------

OTHER_VALUES = [
    "0", "-1", "1.5", "1e3", "1" + "0" * 400, "-0.0", ".inf", ".nan", "true", "no", "null", "~", "", "[]", "{}",
    "[1, 2]", "[a, [b]]", "{a: 1}", "{kind: item}", "'text'", '"text"', "text with spaces", "2001-12-14",
    "0x1F", "&anchor [1]", "*nowhere", "!!binary aGVsbG8=", "!!python/name:os.system", "|\n  block", ">\n  folded",
    "u is character", "dist(u.position, v.position)", "dot(u.forward, v.forward)", "had(hold)", "v.side(front)",
    "u.radius + v.radius", "(", "dist(", "u is", "- item", "? key", "'unterminated", "[unterminated", "{a: [}",
    "character", "furniture", "position", "orientation", "attachment", "seat", "hand", "top", "u", "v",
]
CHARACTERS = st.sampled_from(list("abcxyz019:{}[],'\"#-&*!|>%@` \t.()^+/") + ["\n", "\\"])


@st.composite
def mutated_specs(draw):
    lines = TEXTS[draw(st.sampled_from(sorted(TEXTS)))].splitlines(keepends=True)
    for _ in range(draw(st.integers(1, 4))):
        if not lines:
            break
        i = draw(st.integers(0, len(lines) - 1))
        operation = draw(st.sampled_from(["delete", "duplicate", "swap", "character", "value", "truncate",
                                          "indent", "dedent"]))
        if operation == "delete":
            del lines[i]
        elif operation == "duplicate":
            lines.insert(draw(st.integers(0, len(lines))), lines[i])
        elif operation == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif operation == "character" and lines[i].strip():
            k = draw(st.integers(0, len(lines[i]) - 1))
            how = draw(st.sampled_from(["replace", "insert", "delete"]))
            new = draw(CHARACTERS)
            lines[i] = lines[i][:k] + ("" if how == "delete" else new) + lines[i][k + (how != "insert"):]
        elif operation == "value" and ":" in lines[i]:
            # replace what follows one of the line's colons by a value of another type
            colons = [k for k, c in enumerate(lines[i]) if c == ":"]
            k = draw(st.sampled_from(colons))
            lines[i] = lines[i][:k + 1] + " " + draw(st.sampled_from(OTHER_VALUES)) + "\n"
        elif operation == "truncate":
            text = "".join(lines)
            cut = draw(st.integers(0, len(text)))
            lines = text[:cut].splitlines(keepends=True)
        elif operation == "indent":
            lines[i] = "  " + lines[i]
        elif operation == "dedent":
            lines[i] = lines[i][2:] if lines[i].startswith("  ") else lines[i]
    return "".join(lines)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_specs())
def test_mutated_specs(text):
    parses_or_fails_cleanly(text)


def test_the_shipped_specs_are_valid():
    assert "restaurant.yaml" in TEXTS
    for name, text in TEXTS.items():
        assert parses_or_fails_cleanly(text, name) is not None, name


# -- random expressions -------------------------------------------------------------------------------------

EXPRESSION_BITS = st.sampled_from([
    "u", "v", ".", "position", "forward", "head_forward", "head", "hand", "seat", "boundary", "side", "top",
    "radius", "height", "(", ")", ",", "+", "-", "*", "/", "^", " ", "1", "0.5", "2e3", ".5", "pi", "dist", "dot",
    "dir", "norm", "unit", "nearest", "normal", "exp", "min", "max", "clip", "abs", "front", "'wine glass'", '"x"',
    "is", "not", "and", "or", "true", "false", "had", "has", "will", "hold", "character", "$", "\n", "\t", "é",
])
EXPRESSIONS = st.lists(EXPRESSION_BITS, max_size=25).map("".join) | st.text(max_size=60)


def parsed_or_clean_error(parse, text):
    try:
        node = parse(text)
    except SpecError as error:
        assert error.line >= 1 and error.column >= 1, str(error)
        assert error.line <= lines_of(text) + 1
        return None
    # what parses writes back to text that parses to the same thing
    assert ast.unparse(parse(ast.unparse(node))) == ast.unparse(node)
    return node


@FUZZ
@given(EXPRESSIONS)
def test_random_expressions(text):
    parsed_or_clean_error(parse_expression, text)


@FUZZ
@given(EXPRESSIONS)
def test_random_conditions(text):
    parsed_or_clean_error(parse_condition, text)


MINI = """\
format: activity-snippets/spec
version: 1
venue: fuzz
nodes:
  person: {kind: character}
  desk: {kind: furniture, footprint: {box: [1.0, 0.6]}, tops: {top: {height: 0.75}}}
  cup: {kind: item, footprint: {circle: 0.05}}
edges:
  relation:
    reverse: reverse relation
    when: %(when)s
    templates:
      - {kind: position, D: 0.5, d: %(d)s}
      - {kind: orientation, s: %(s)s}
  hold:
    reverse: held by
    templates: []
"""


# well-formed but often ill-typed expressions: they get past the parser and exercise the type checker
ATTRIBUTE_NAMES = ["position", "forward", "head_forward", "head", "hand", "seat", "boundary", "side(front)",
                   "side(back)", "top", "top(top)", "radius", "height", "posit"]
FUNCTION_NAMES = ["dist", "dist3", "dot", "dir", "norm", "unit", "nearest", "normal", "exp", "log", "sqrt", "abs",
                  "cos", "sin", "min", "max", "clip", "mystery"]
WELL_FORMED = st.recursive(
    st.one_of(st.sampled_from(["0", "0.5", "2", "pi", "u", "v"]),
              st.tuples(st.sampled_from(["u", "v"]), st.sampled_from(ATTRIBUTE_NAMES)).map(".".join)),
    lambda inner: st.one_of(
        st.tuples(st.sampled_from(FUNCTION_NAMES), st.lists(inner, max_size=3)).map(
            lambda t: f"{t[0]}({', '.join(t[1])})"),
        st.tuples(inner, st.sampled_from("+-*/^"), inner).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
        inner.map(lambda x: f"-{x}"),
    ), max_leaves=8)


@FUZZ
@given(WELL_FORMED, WELL_FORMED)
def test_well_formed_expressions_inside_a_spec(d, s):
    """What the checker accepts compiles and evaluates over a batch; what it refuses, it places."""
    text = MINI % {"d": quoted(d), "s": quoted(s), "when": quoted("true")}
    spec = parses_or_fails_cleanly(text)
    if spec is None:
        return
    for u, v in spec.pairs(spec.edges["relation"]):
        frame = KeyframeDescription((Node("a", u.name), Node("b", v.name)), (Edge("a", "b", frozenset({"relation"})),))
        compiled = compile_constraints(spec, [frame])
        state = np.random.default_rng(0).normal(size=(3, 1, 2, 5))
        with np.errstate(all="ignore"):
            assert compiled.cost(state).shape == (3,)


def quoted(text: str) -> str:
    return "'" + text.replace("'", "''").replace("\n", " ") + "'"


@FUZZ
@given(EXPRESSIONS, EXPRESSIONS, EXPRESSIONS)
def test_random_expressions_inside_a_spec(d, s, when):
    """Whatever the checker accepts compiles and evaluates over a batch without an exception."""
    spec = parses_or_fails_cleanly(MINI % {"d": quoted(d), "s": quoted(s), "when": quoted(when)})
    if spec is None:
        return
    for u, v in spec.pairs(spec.edges["relation"]):
        frame = KeyframeDescription((Node("a", u.name), Node("b", v.name)), (Edge("a", "b", frozenset({"relation"})),))
        compiled = compile_constraints(spec, [frame])
        state = np.random.default_rng(0).normal(size=(3, 1, 2, 5))
        with np.errstate(all="ignore"):  # log(-1) and 1/0 are the spec author's business, not a crash
            assert compiled.cost(state).shape == (3,)


@settings(max_examples=100, deadline=None)
@given(st.sampled_from(["d", "s", "when"]), st.sampled_from(["dist(u.position, v.position)", "u is character"]),
       st.integers(0, 40))
def test_errors_in_expressions_are_placed_inside_the_spec(key, good, cut):
    """A broken expression's error lies on the template's line, inside the expression's text."""
    values = {"d": quoted("dist(u.position, v.position)"), "s": quoted("dot(u.forward, v.forward)"),
              "when": quoted("true")}
    broken = (good + " $")[: max(cut, 1)] + " $"
    values[key] = quoted(broken)
    text = MINI % values
    with pytest.raises(SpecError) as info:
        parse_spec(text, "fuzz.yaml")
    error = info.value
    line = text.splitlines()[error.line - 1]
    start = line.index(values[key])
    assert start < error.column <= start + len(values[key]), str(error)
