"""Parse spec expressions with the Lark grammar in ``expressions.lark`` into :mod:`dsl.ast` nodes.

Expressions are parsed, never evaluated as Python. Parse errors keep Lark's position and expected
tokens, shifted to the place of the expression inside the spec file.
"""

from __future__ import annotations

import math
import os
import stat
from dataclasses import dataclass, field
from functools import cache
from importlib import resources

import lark

from dsl import ast
from dsl.errors import SpecError


@dataclass(frozen=True)
class Origin:
    """Where an expression's text starts inside a spec file (1-based line and column).

    ``positions``, when known, holds the file position of every character of the expression's text
    (and one more for its end): a YAML scalar's value is not always a verbatim copy of the file
    (quotes, block indentation, lines folded into one).
    """

    path: str = "<expression>"
    line: int = 1
    column: int = 1
    source: str | None = None  # the whole file, for the caret display
    positions: tuple[tuple[int, int], ...] | None = field(default=None, repr=False, compare=False)

    def at(self, line: int, column: int, offset: int | None = None) -> tuple[int, int]:
        """File position of a position inside the expression's text: 1-based line and column, or the
        0-based character ``offset`` when known."""
        if self.positions and offset is not None:
            return self.positions[max(0, min(offset, len(self.positions) - 1))]
        if line == 1:
            return self.line, self.column + column - 1
        return self.line + line - 1, column


CACHE_ENV = "SNIPPET_CACHE"  # a folder for the parser tables (default: $XDG_CACHE_HOME or ~/.cache, activity-snippets)


def _cache_file() -> str | bool:
    """Where Lark keeps the grammar's LALR tables between processes, or False where no folder of this user's
    takes them. Building them is a fifth of a second, every process that reads a spec; the file is keyed by the
    grammar's, the options' and Lark's hash (Lark checks it and builds again when any changed), and lies in a
    folder only this user can write, since Lark reads it with pickle."""
    base = os.environ.get(CACHE_ENV) or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "activity-snippets")
    try:
        os.makedirs(base, mode=0o700, exist_ok=True)
        info = os.stat(base)
        if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.getuid() or info.st_mode & 0o022 \
                or not os.access(base, os.W_OK):
            return False
    except (OSError, AttributeError):  # no home, a read-only one; no getuid off POSIX
        return False
    return os.path.join(base, "expressions.lark.tables")


@cache
def _parser() -> lark.Lark:
    grammar = resources.files("dsl").joinpath("expressions.lark").read_text()
    return lark.Lark(grammar, start=["expr", "cond"], parser="lalr", propagate_positions=True,
                     maybe_placeholders=True, cache=_cache_file())


_TOKEN_NAMES = {
    "NAME": "a name", "NUMBER": "a number", "STRING": "a quoted label", "LPAR": "'('", "RPAR": "')'",
    "COMMA": "','", "DOT": "'.'", "PLUS": "'+'", "MINUS": "'-'", "STAR": "'*'", "SLASH": "'/'",
    "CIRCUMFLEX": "'^'", "AND": "'and'", "OR": "'or'", "NOT": "'not'", "IS": "'is'", "TRUE": "'true'",
    "FALSE": "'false'", "$END": "the end of the expression",
}


def _describe_expected(expected) -> str:
    names = sorted({_TOKEN_NAMES.get(t, t) for t in expected})
    return ", ".join(names)


class _ToAst(lark.Transformer):
    """Builds :mod:`dsl.ast` nodes; method names are the grammar's rule aliases."""

    def __init__(self, origin: Origin):
        super().__init__()
        self.origin = origin

    def _pos(self, meta_or_token) -> tuple[int, int]:
        line = getattr(meta_or_token, "line", 1)
        column = getattr(meta_or_token, "column", 1)
        return self.origin.at(line, column, getattr(meta_or_token, "start_pos", None))

    @lark.v_args(meta=True)
    def number(self, meta, children):
        value = float(children[0])
        if not math.isfinite(value):
            line, column = self._pos(meta)
            raise SpecError(f"the number {str(children[0])[:20]} is too large", self.origin.path, line, column,
                            self.origin.source)
        return ast.Number(*self._pos(meta), value)

    @lark.v_args(meta=True)
    def name(self, meta, children):
        return ast.Name(*self._pos(meta), str(children[0]))

    @lark.v_args(meta=True)
    def call(self, meta, children):
        function, args = children
        return ast.Call(*self._pos(meta), str(function), tuple(args or ()))

    def args(self, children):
        return list(children)

    def label(self, children):
        token = children[0]
        text = str(token)
        return text[1:-1] if token.type == "STRING" else text

    edge = label

    @lark.v_args(meta=True)
    def attr(self, meta, children):
        target, name = children
        return ast.Attr(*self._pos(meta), target, str(name))

    @lark.v_args(meta=True)
    def attr_arg(self, meta, children):
        target, name, label = children
        return ast.Attr(*self._pos(meta), target, str(name), label)

    def _binop(op):  # noqa: N805 - a factory used in the class body
        @lark.v_args(meta=True)
        def method(self, meta, children):
            left, right = children
            return ast.BinOp(*self._pos(meta), op, left, right)
        return method

    add, sub, mul, div, pow = _binop("+"), _binop("-"), _binop("*"), _binop("/"), _binop("^")

    @lark.v_args(meta=True)
    def neg(self, meta, children):
        return ast.Neg(*self._pos(meta), children[0])

    @lark.v_args(meta=True)
    def is_(self, meta, children):
        subject, label = children
        return ast.Is(*self._pos(meta), str(subject), label)

    @lark.v_args(meta=True)
    def is_not(self, meta, children):
        subject, label = children
        return ast.Is(*self._pos(meta), str(subject), label, negated=True)

    @lark.v_args(meta=True)
    def edge_test(self, meta, children):
        when, category = children
        return ast.EdgeTest(*self._pos(meta), str(when), category)

    @lark.v_args(meta=True)
    def edge_test_to(self, meta, children):
        when, category, target = children
        return ast.EdgeTest(*self._pos(meta), str(when), category, str(target))

    @lark.v_args(meta=True)
    def and_(self, meta, children):
        return ast.BoolOp(*self._pos(meta), "and", *children)

    @lark.v_args(meta=True)
    def or_(self, meta, children):
        return ast.BoolOp(*self._pos(meta), "or", *children)

    @lark.v_args(meta=True)
    def not_(self, meta, children):
        return ast.Not(*self._pos(meta), children[0])

    @lark.v_args(meta=True)
    def true(self, meta, children):
        return ast.Const(*self._pos(meta), True)

    @lark.v_args(meta=True)
    def false(self, meta, children):
        return ast.Const(*self._pos(meta), False)


def _parse(text: str, start: str, origin: Origin) -> ast.Node:
    if not isinstance(text, str):
        raise SpecError(f"expected an expression (text), got {type(text).__name__}",
                        origin.path, origin.line, origin.column, origin.source)
    if not text.strip():
        raise SpecError("empty expression", origin.path, origin.line, origin.column, origin.source)
    try:
        tree = _parser().parse(text, start=start)
    except lark.exceptions.UnexpectedToken as error:
        expected = _describe_expected(error.expected)
        if error.token.type == "$END":
            lines = text.rstrip().splitlines()
            line, column = origin.at(len(lines), len(lines[-1]) + 1, len(text.rstrip()))
            raise SpecError(f"expression {text!r} ends too early; expected {expected}",
                            origin.path, line, column, origin.source) from None
        line, column = origin.at(error.line, error.column, error.token.start_pos)
        raise SpecError(f"unexpected {str(error.token)!r} in expression {text!r}; expected {expected}",
                        origin.path, line, column, origin.source) from None
    except lark.exceptions.UnexpectedCharacters as error:
        line, column = origin.at(error.line, error.column, error.pos_in_stream)
        expected = f"; expected {_describe_expected(error.allowed)}" if error.allowed else ""
        raise SpecError(f"unexpected character {text[error.pos_in_stream]!r} in expression {text!r}{expected}",
                        origin.path, line, column, origin.source) from None
    except lark.exceptions.UnexpectedEOF as error:
        line, column = origin.at(1, len(text) + 1, len(text))
        raise SpecError(f"expression {text!r} ends too early; expected "
                        f"{_describe_expected(error.expected)}", origin.path, line, column,
                        origin.source) from None
    try:
        return _ToAst(origin).transform(tree)
    except (RecursionError, lark.exceptions.VisitError) as error:
        # the transformer recurses once per nesting level; Lark wraps errors raised inside it
        if isinstance(error, lark.exceptions.VisitError) and isinstance(error.orig_exc, SpecError):
            raise error.orig_exc from None
        if isinstance(error, lark.exceptions.VisitError) and not isinstance(error.orig_exc, RecursionError):
            raise
        raise SpecError(f"expression nested too deeply ({len(text)} characters)", origin.path, origin.line,
                        origin.column, origin.source) from None


def parse_expression(text: str, origin: Origin = Origin()) -> ast.Node:
    """Parse a cost-side expression (distance, suitability, number).

    Examples
    --------
    >>> parse_expression("dist(u.position, v.position)")  # doctest: +ELLIPSIS
    Call(line=1, column=1, function='dist', args=(Attr(...), Attr(...)))
    >>> parse_expression("2 *")
    Traceback (most recent call last):
    ...
    dsl.errors.SpecError: <expression>:1:4: expression '2 *' ends too early; expected ...
    """
    return _parse(text, "expr", origin)


def parse_condition(text: str, origin: Origin = Origin()) -> ast.Node:
    """Parse a condition such as ``u is character and not v is desk``.

    Examples
    --------
    >>> from dsl.ast import unparse
    >>> unparse(parse_condition("u is character and (v is 'wine glass' or had(hold))"))
    'u is character and (v is "wine glass" or had(hold))'
    """
    return _parse(text, "cond", origin)
