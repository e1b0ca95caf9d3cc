"""The expression grammar (dsl/expressions.lark) and its parse errors, inside and outside a spec file."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from dsl import ast
from dsl.errors import SpecError
from dsl.parser import Origin, parse_condition, parse_expression
from dsl.spec import parse_spec

RESTAURANT = "specs/restaurant.yaml"


def shape(node):
    """An AST as nested tuples without positions, to compare trees."""
    if isinstance(node, ast.Number):
        return node.value
    if isinstance(node, ast.Name):
        return node.name
    if isinstance(node, ast.Attr):
        return ("attr", shape(node.target), node.name, node.label)
    if isinstance(node, ast.Call):
        return (node.function, *map(shape, node.args))
    if isinstance(node, ast.BinOp | ast.BoolOp):
        return (node.op, shape(node.left), shape(node.right))
    if isinstance(node, ast.Neg):
        return ("neg", shape(node.operand))
    if isinstance(node, ast.Not):
        return ("not", shape(node.operand))
    if isinstance(node, ast.Is):
        return ("is not" if node.negated else "is", node.subject, node.label)
    if isinstance(node, ast.EdgeTest):
        return (node.when, node.category)
    if isinstance(node, ast.Const):
        return node.value
    raise TypeError(node)


def expr(text):
    return shape(parse_expression(text))


def cond(text):
    return shape(parse_condition(text))


# -- the grammar --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("text, tree", [
    ("1 + 2 * 3", ("+", 1.0, ("*", 2.0, 3.0))),
    ("(1 + 2) * 3", ("*", ("+", 1.0, 2.0), 3.0)),
    ("1 - 2 - 3", ("-", ("-", 1.0, 2.0), 3.0)),  # left-associative
    ("8 / 4 / 2", ("/", ("/", 8.0, 4.0), 2.0)),
    ("2 ^ 3 ^ 2", ("^", 2.0, ("^", 3.0, 2.0))),  # right-associative
    ("-2 ^ 2", ("neg", ("^", 2.0, 2.0))),  # the power binds tighter than the sign
    ("2 ^ -1", ("^", 2.0, ("neg", 1.0))),
    ("2 * -u.radius", ("*", 2.0, ("neg", ("attr", "u", "radius", None)))),
    ("+1", 1.0),
    ("- -1", ("neg", ("neg", 1.0))),
    ("1.5e-3 + .5 + 2.", ("+", ("+", 0.0015, 0.5), 2.0)),
    ("pi / 2", ("/", "pi", 2.0)),
    ("u.radius + v.radius * 2", ("+", ("attr", "u", "radius", None), ("*", ("attr", "v", "radius", None), 2.0))),
    ("dist(u.position, nearest(v.boundary, u.position))",
     ("dist", ("attr", "u", "position", None), ("nearest", ("attr", "v", "boundary", None),
                                                ("attr", "u", "position", None)))),
    ("max(1, 2, 3)", ("max", 1.0, 2.0, 3.0)),
    ("f()", ("f",)),
    ("v.side(front)", ("attr", "v", "side", "front")),
    ("v.side('front')", ("attr", "v", "side", "front")),
    ('v.top("upper shelf")', ("attr", "v", "top", "upper shelf")),
    ("-normal(v.boundary, u.position)", ("neg", ("normal", ("attr", "v", "boundary", None),
                                                 ("attr", "u", "position", None)))),
    ("(u).position", ("attr", "u", "position", None)),
    ("dist(u.position,\n  v.position)", ("dist", ("attr", "u", "position", None), ("attr", "v", "position", None))),
])
def test_expression_trees(text, tree):
    assert expr(text) == tree


@pytest.mark.parametrize("text, tree", [
    ("u is character", ("is", "u", "character")),
    ("v is not furniture", ("is not", "v", "furniture")),
    ("v is 'wine glass'", ("is", "v", "wine glass")),
    ('v is "wine glass"', ("is", "v", "wine glass")),
    ("not u is a and v is b", ("and", ("not", ("is", "u", "a")), ("is", "v", "b"))),
    ("u is a or v is b and v is c", ("or", ("is", "u", "a"), ("and", ("is", "v", "b"), ("is", "v", "c")))),
    ("(u is a or v is b) and v is c", ("and", ("or", ("is", "u", "a"), ("is", "v", "b")), ("is", "v", "c"))),
    ("u is a and v is b and v is c", ("and", ("and", ("is", "u", "a"), ("is", "v", "b")), ("is", "v", "c"))),
    ("not not true", ("not", ("not", True))),
    ("false or true", ("or", False, True)),
    ("had(hold) and not has(hold)", ("and", ("had", "hold"), ("not", ("has", "hold")))),
    ("will('in contact with')", ("will", "in contact with")),
    ("u is character and had(hold) and not has(hold)",
     ("and", ("and", ("is", "u", "character"), ("had", "hold")), ("not", ("has", "hold")))),
])
def test_condition_trees(text, tree):
    assert cond(text) == tree


def test_nodes_remember_their_column():
    node = parse_expression("dot(u.forward, dir(u.head, v.position))")
    assert (node.line, node.column) == (1, 1)
    inner = node.args[1]
    assert (inner.function, inner.column) == ("dir", 16)
    assert inner.args[1].column == 28  # v.position
    condition = parse_condition("u is character and not has(hold)")
    assert condition.right.column == 20 and condition.right.operand.column == 24


def test_origin_shifts_positions_into_the_file():
    node = parse_expression("dist(u.position, v.position)", Origin("spec.yaml", line=12, column=9))
    assert (node.line, node.column) == (12, 9)
    assert (node.args[1].line, node.args[1].column) == (12, 26)
    # later lines of a multi-line text keep their own columns
    node = parse_expression("dist(u.position,\n  v.position)", Origin("spec.yaml", line=12, column=9))
    assert (node.args[1].line, node.args[1].column) == (13, 3)


# -- parse errors -------------------------------------------------------------------------------------------


def error(parse, text, origin=None) -> SpecError:
    with pytest.raises(SpecError) as info:
        parse(text, origin or Origin())
    return info.value


def test_an_unexpected_token_lists_what_was_expected():
    e = error(parse_expression, "dist(u.position,, v.position)")
    assert (e.line, e.column) == (1, 17)
    assert e.message.startswith("unexpected ',' in expression")
    assert "expected '(', '+', '-', a name, a number" in e.message


def test_an_expression_that_ends_too_early():
    e = error(parse_expression, "2 *")
    assert (e.line, e.column) == (1, 4)
    assert e.message == "expression '2 *' ends too early; expected '(', '+', '-', a name, a number"
    e = error(parse_expression, "dist(u.position, v.position   ")
    assert (e.line, e.column) == (1, 28)
    assert "ends too early; expected ')', ','" in e.message


def test_an_unexpected_character():
    e = error(parse_expression, "u.radius > 1")
    assert (e.line, e.column) == (1, 10)
    assert e.message.startswith("unexpected character '>' in expression 'u.radius > 1'; expected ")
    e = error(parse_condition, "u is $x")
    assert (e.line, e.column) == (1, 6)
    assert e.message.endswith("expected a name, a quoted label")


def test_conditions_and_expressions_are_different_languages():
    e = error(parse_expression, "u is character")
    assert e.message.startswith("unexpected 'is'") and (e.line, e.column) == (1, 3)
    e = error(parse_condition, "1 + 2")
    assert e.message.startswith("unexpected '1'")


def test_empty_and_non_text_expressions():
    assert error(parse_expression, "   ").message == "empty expression"
    assert error(parse_expression, 0.5).message == "expected an expression (text), got float"
    assert error(parse_condition, ["u is a"]).message == "expected an expression (text), got list"


def test_an_unterminated_label():
    e = error(parse_condition, "v is 'wine glass")
    assert (e.line, e.column) == (1, 6)
    assert "unexpected character \"'\"" in e.message


def test_a_number_too_large():
    e = error(parse_expression, "1 + 1e999")
    assert e.message == "the number 1e999 is too large" and (e.line, e.column) == (1, 5)


@pytest.mark.parametrize("text", ["-" * 3000 + "1", "1" + " + 1" * 3000, "not " * 3000 + "true",
                                  "2 ^ " * 3000 + "2", "u.a" + ".b" * 3000])
def test_deep_nesting_is_an_error_not_a_crash(text):
    parse = parse_condition if text.startswith("not") else parse_expression
    assert error(parse, text).message.startswith("expression nested too deeply")


def test_the_error_message_has_the_line_and_a_caret():
    source = "edges:\n  near:\n    d: dist(u.position, v.position $)\n"
    e = error(parse_expression, "dist(u.position, v.position $)", Origin("spec.yaml", 3, 8, source))
    head, line, caret = str(e).splitlines()
    assert head.startswith("spec.yaml:3:36: unexpected character '$' in expression 'dist(u.position, v.position $)'; "
                           "expected ") and "')'" in head
    assert line == "        d: dist(u.position, v.position $)"
    assert caret == "                                       ^"


# -- unparse writes back what parses to the same tree -------------------------------------------------------

LABELS = st.sampled_from(["front", "wine glass", "true", "and", "café", 'say "hi"', "x_1"])
ATOMS = st.one_of(
    st.floats(min_value=0, max_value=1e20, allow_nan=False).map(lambda x: ast.Number(1, 1, x)),
    st.sampled_from(["pi", "u", "v"]).map(lambda n: ast.Name(1, 1, n)),
    st.tuples(st.sampled_from(["u", "v"]), st.sampled_from(["position", "side", "top"]),
              st.none() | LABELS).map(lambda t: ast.Attr(1, 1, ast.Name(1, 1, t[0]), t[1], t[2])),
)
EXPRESSIONS = st.recursive(ATOMS, lambda inner: st.one_of(
    st.tuples(st.sampled_from("+-*/^"), inner, inner).map(lambda t: ast.BinOp(1, 1, *t)),
    inner.map(lambda x: ast.Neg(1, 1, x)),
    st.tuples(st.sampled_from(["dist", "max"]), st.lists(inner, max_size=3)).map(
        lambda t: ast.Call(1, 1, t[0], tuple(t[1]))),
    st.tuples(inner, st.sampled_from(["position", "radius"])).map(lambda t: ast.Attr(1, 1, t[0], t[1])),
), max_leaves=12)
CONDITIONS = st.recursive(st.one_of(
    st.tuples(st.sampled_from(["u", "v"]), LABELS, st.booleans()).map(lambda t: ast.Is(1, 1, *t)),
    st.tuples(st.sampled_from(["had", "has", "will"]), LABELS).map(lambda t: ast.EdgeTest(1, 1, *t)),
    st.booleans().map(lambda b: ast.Const(1, 1, b)),
), lambda inner: st.one_of(
    st.tuples(st.sampled_from(["and", "or"]), inner, inner).map(lambda t: ast.BoolOp(1, 1, *t)),
    inner.map(lambda x: ast.Not(1, 1, x)),
), max_leaves=10)


@given(EXPRESSIONS)
def test_unparse_round_trips_expressions(tree):
    assert expr(ast.unparse(tree)) == shape(tree)


@given(CONDITIONS)
def test_unparse_round_trips_conditions(tree):
    assert cond(ast.unparse(tree)) == shape(tree)


# -- positions inside a YAML file: plain, quoted and block scalars ------------------------------------------


def restaurant() -> str:
    with open(RESTAURANT, encoding="utf-8") as handle:
        return handle.read()


ORIGINAL = "s: dot(u.head_forward, dir(u.head, v.position))"


def place_of(text: str, needle: str, after: str = "") -> tuple[int, int]:
    """1-based line and column of the first ``needle`` after ``after`` in ``text``."""
    index = text.index(needle, text.index(after) if after else 0)
    line = text.count("\n", 0, index) + 1
    return line, index - (text.rfind("\n", 0, index) + 1) + 1


def spec_error(text: str) -> SpecError:
    with pytest.raises(SpecError) as info:
        parse_spec(text, "restaurant.yaml")
    return info.value


@pytest.mark.parametrize("written, marker", [
    # plain scalar
    ("s: dot(u.head_forward, dir(u.head, v.position) $)", "$"),
    # single and double quoted: the column counts the quote
    ("s: 'dot(u.head_forward, dir(u.head, v.position) $)'", "$"),
    ('s: "dot(u.head_forward, dir(u.head, v.position) $)"', "$"),
    # a plain scalar folded over two lines
    ("s: dot(u.head_forward,\n          dir(u.head, v.position) $)", "$"),
    # literal and folded block scalars, the error on their second line
    ("s: |\n          dot(u.head_forward,\n            dir(u.head, v.position) $)", "$"),
    ("s: >-\n          dot(u.head_forward,\n            dir(u.head, v.position) $)", "$"),
    ("s: | # a comment with a $ in it\n          dot(u.head_forward,\n            dir(u.head, v.position) $)", ") $"),
])
def test_parse_errors_point_into_the_yaml(written, marker):
    base = restaurant()
    assert base.count(ORIGINAL) == 1
    text = base.replace(ORIGINAL, written)
    e = spec_error(text)
    line, column = place_of(text, marker, after=written)
    column += marker.index("$")
    assert (e.line, e.column) == (line, column)
    assert e.message.startswith("edges.look at.templates[0].s: unexpected character '$'")
    lines = str(e).splitlines()
    assert lines[0].startswith(f"restaurant.yaml:{line}:{column}: ")
    # the offending line, then a caret under the offending character
    assert lines[1] == "    " + text.splitlines()[line - 1]
    assert lines[2] == "    " + " " * (column - 1) + "^"


@pytest.mark.parametrize("written", [
    "s: dot(u.head_forward, dir(u.head, v.postion))",
    "s: \"dot(u.head_forward, dir(u.head, v.postion))\"",
    "s: dot(u.head_forward,\n          dir(u.head, v.postion))",
    "s: |\n          dot(u.head_forward,\n              dir(u.head, v.postion))",
    "s: >\n          dot(u.head_forward,\n              dir(u.head, v.postion))",
])
def test_semantic_errors_point_into_the_yaml_too(written):
    text = restaurant().replace(ORIGINAL, written)
    e = spec_error(text)
    assert (e.line, e.column) == place_of(text, "v.postion", after=written)
    assert e.message == ("edges.look at.templates[0].s: unknown attribute 'postion'; did you mean 'position'?")


def test_an_expression_ending_too_early_points_after_its_last_character():
    written = "s: |\n          dot(u.head_forward,\n            dir(u.head, v.position)\n"
    text = restaurant().replace(ORIGINAL + "\n", written)
    e = spec_error(text)
    line, column = place_of(text, "v.position)", after=written)
    assert (e.line, e.column) == (line, column + len("v.position)"))
    assert "ends too early; expected ')', ','" in e.message


def test_a_block_scalar_expression_parses():
    written = "s: |\n          dot(u.head_forward,\n              dir(u.head, v.position))"
    spec = parse_spec(restaurant().replace(ORIGINAL, written), "restaurant.yaml")
    template = spec.edges["look at"].templates[0]
    assert ast.unparse(template.s) == "dot(u.head_forward, dir(u.head, v.position))"
