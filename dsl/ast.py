"""The expression AST: small frozen dataclasses that remember where they came from.

Every node carries ``line`` and ``column`` *in the spec file* (1-based), so that the
checker and the compiler can point at the exact place of a mistake.
"""

from __future__ import annotations

import re
from dataclasses import dataclass


@dataclass(frozen=True)
class Node:
    line: int
    column: int


# -- cost-side expressions ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Number(Node):
    value: float


@dataclass(frozen=True)
class Name(Node):
    """A bare name: ``u``, ``v`` or a constant such as ``pi``."""

    name: str


@dataclass(frozen=True)
class Attr(Node):
    """``u.position``, ``v.side(front)``: an attribute of an instance, with an optional label."""

    target: Node
    name: str
    label: str | None = None


@dataclass(frozen=True)
class Call(Node):
    function: str
    args: tuple[Node, ...]


@dataclass(frozen=True)
class BinOp(Node):
    op: str  # one of + - * / ^
    left: Node
    right: Node


@dataclass(frozen=True)
class Neg(Node):
    operand: Node


# -- conditions ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Is(Node):
    """``u is character`` / ``v is not desk``: a test on an instance's category, kind or roles."""

    subject: str  # "u" or "v"
    label: str
    negated: bool = False


@dataclass(frozen=True)
class EdgeTest(Node):
    """``has(hold)``, ``had(hold)``, ``will(hold)``: is there an edge u -> v of this category in the
    current, the previous or the next keyframe; ``has(on the side of, any)``: from u to any node;
    ``has(hold, others)``: from any node but u to v (somebody else holds v)."""

    when: str  # "had" | "has" | "will"
    category: str
    target: str = "v"  # "v" | "any" | "others"


@dataclass(frozen=True)
class BoolOp(Node):
    op: str  # "and" | "or"
    left: Node
    right: Node


@dataclass(frozen=True)
class Not(Node):
    operand: Node


@dataclass(frozen=True)
class Const(Node):
    value: bool


def walk(node: Node):
    """Yield ``node`` and every node below it, depth first.

    Examples
    --------
    >>> from dsl.parser import parse_expression
    >>> [type(n).__name__ for n in walk(parse_expression("dist(u.position, v.position)"))]
    ['Call', 'Attr', 'Name', 'Attr', 'Name']
    """
    yield node
    if isinstance(node, Attr):
        yield from walk(node.target)
    elif isinstance(node, Call):
        for arg in node.args:
            yield from walk(arg)
    elif isinstance(node, BinOp | BoolOp):
        yield from walk(node.left)
        yield from walk(node.right)
    elif isinstance(node, Neg | Not):
        yield from walk(node.operand)


def unparse(node: Node) -> str:
    """Write an expression back as text (fully parenthesised where precedence needs it).

    Examples
    --------
    >>> from dsl.parser import parse_expression
    >>> unparse(parse_expression("dot(u.forward, -normal(v.side('front'), u.position))"))
    'dot(u.forward, -normal(v.side(front), u.position))'
    >>> unparse(parse_expression("(1 + 2) * 3"))
    '(1 + 2) * 3'
    """
    return _unparse(node, 0)


_PRECEDENCE = {"+": 1, "-": 1, "*": 2, "/": 2, "^": 4, "or": 1, "and": 2}


_KEYWORDS = frozenset({"and", "or", "not", "is", "true", "false"})
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")  # the grammar's NAME: ASCII only, unlike str.isidentifier


def _label(text: str) -> str:
    if _NAME.fullmatch(text) and text not in _KEYWORDS:
        return text
    return f"'{text}'" if '"' in text else f'"{text}"'


def _unparse(node: Node, outer: int) -> str:
    if isinstance(node, Number):
        value = node.value
        return str(int(value)) if value == int(value) and abs(value) < 1e15 else repr(value)
    if isinstance(node, Name):
        return node.name
    if isinstance(node, Attr):
        target = _unparse(node.target, 5)
        base = f"{f'({target})' if isinstance(node.target, Number) else target}.{node.name}"
        return base if node.label is None else f"{base}({_label(node.label)})"
    if isinstance(node, Call):
        return f"{node.function}({', '.join(_unparse(a, 0) for a in node.args)})"
    if isinstance(node, Neg):
        # a power's base and an attribute's owner are postfix expressions: a sign needs parentheses there
        text = f"-{_unparse(node.operand, 3)}"
        return f"({text})" if outer >= 5 else text
    if isinstance(node, Not):
        return f"not {_unparse(node.operand, 3)}"
    if isinstance(node, BinOp | BoolOp):
        prec = _PRECEDENCE[node.op]
        if node.op == "^":  # right-associative: the left operand needs parentheses at equal precedence
            text = f"{_unparse(node.left, prec + 1)} ^ {_unparse(node.right, prec)}"
        else:  # left-associative: the right operand needs parentheses at equal precedence
            text = f"{_unparse(node.left, prec)} {node.op} {_unparse(node.right, prec + 1)}"
        return f"({text})" if prec < outer else text
    if isinstance(node, Is):
        return f"{node.subject} is {'not ' if node.negated else ''}{_label(node.label)}"
    if isinstance(node, EdgeTest):
        to = "" if node.target == "v" else f", {node.target}"
        return f"{node.when}({_label(node.category)}{to})"
    if isinstance(node, Const):
        return "true" if node.value else "false"
    raise TypeError(f"not an expression node: {node!r}")
