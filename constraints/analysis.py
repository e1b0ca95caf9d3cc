"""What a checked expression depends on, read from the declarations of its attributes.

The solver evaluates constraints incrementally and merges groups that compute the same function, and
for that it needs to know, per constraint group, which pose columns a closure reads of u and of v,
whether it reads nothing of an instance but its position, and which of the categories' data it uses.
:func:`dependencies` answers from the expression and the :class:`~dsl.signatures.Attribute`
declarations (their ``reads`` and ``of``), so the solver never walks the spec's syntax itself.

Examples
--------
>>> from dsl.parser import parse_expression
>>> from dsl.spec import load_spec
>>> spec = load_spec("specs/restaurant.yaml")
>>> waiter, table = spec.categories["waiter"], spec.categories["table"]
>>> d = dependencies(parse_expression("dist(u.position, nearest(v.boundary, u.position))"), waiter, table)
>>> bin(d.reads_u), bin(d.reads_v), d.position_only_u, d.position_only_v   # columns x y z yaw head: bits 0-4
('0b111', '0b1111', True, False)
>>> dependencies(parse_expression("dot(u.head_forward, u.forward)"), waiter, table).reads_u == 0b11000
True
"""

from __future__ import annotations

from dataclasses import dataclass

from dsl import ast
from dsl.signatures import ATTRIBUTES, NAMES
from dsl.spec import Category
from snippet.state import X, Y, Z

_POSITION = frozenset((X, Y, Z))


@dataclass(frozen=True)
class Dependencies:
    """What an expression ``d(u, v)`` or ``s(u, v)`` reads.

    ``reads_u`` and ``reads_v`` are bit masks of pose columns (bit ``1 << c`` for column ``c`` of
    :mod:`snippet.state`). ``position_only_u`` says that the expression reads nothing of u but its
    position: every attribute of u it uses reads only x, y, z and no category data (so ``u.radius``
    counts as more than the position). ``key`` is equal for two (expression, u category, v category)
    whose closures compute the same function of the poses: the same expression text, and the same
    category data (anchors, sizes, shapes, compared by value) read of u and of v.
    """

    reads_u: int
    reads_v: int
    position_only_u: bool
    position_only_v: bool
    key: tuple
    names_room: bool = False  # it reads the room's geometry (``room``, ``walls``): where an instance stands in it


def dependencies(expression: ast.Node, u: Category, v: Category) -> Dependencies:
    """The :class:`Dependencies` of a checked expression between instances of categories ``u`` and ``v``."""
    used: dict[str, list[tuple[str, str | None]]] = {"u": [], "v": []}
    room = False
    for node in ast.walk(expression):
        if isinstance(node, ast.Attr) and isinstance(node.target, ast.Name):
            used[node.target.name].append((node.name, node.label))
        elif isinstance(node, ast.Name) and node.name in NAMES:
            room = True
    reads_u, only_u, data_u = _target(used["u"], u)
    reads_v, only_v, data_v = _target(used["v"], v)
    return Dependencies(reads_u, reads_v, only_u, only_v, (ast.unparse(expression), data_u, data_v), room)


def _target(attributes: list[tuple[str, str | None]], category: Category) -> tuple[int, bool, tuple]:
    """(pose-column mask, position only, category data read) for the attributes used of one instance."""
    mask = 0
    position_only = True
    data = set()
    for name, label in attributes:
        attribute = ATTRIBUTES[name]
        for column in attribute.reads:
            mask |= 1 << column
        if attribute.of is not None:
            data.add((name, label, attribute.of(category, label)))
            position_only = False
        elif not _POSITION.issuperset(attribute.reads):
            position_only = False
    return mask, position_only, tuple(sorted(data, key=repr))
