"""Read YAML while remembering where every value came from.

PyYAML's composer keeps a start mark on every node; we turn the node tree into plain Python data
and keep a table from each value's key path (``("edges", "hold", "templates", 0, "D")``) to its
line, column and scalar style, so later passes can report ``file:line:col``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import yaml

from dsl.errors import SpecError
from dsl.parser import Origin

Path = tuple[str | int, ...]


@dataclass(frozen=True)
class Place:
    line: int  # 1-based
    column: int  # 1-based
    style: str | None = None  # YAML scalar style: None (plain), "'", '"', "|", ">"


@dataclass
class Document:
    """Plain data of a YAML file plus the place of every value in it."""

    path: str
    text: str
    data: object
    places: dict[Path, Place] = field(default_factory=dict)
    key_places: dict[Path, Place] = field(default_factory=dict)

    def place(self, path: Path) -> Place:
        """The place of the value at ``path``, or of its closest enclosing value."""
        path = tuple(path)
        while path and path not in self.places:
            path = path[:-1]
        return self.places.get(path, Place(1, 1))

    def error(self, path: Path, message: str, *, key: bool = False) -> SpecError:
        """A :class:`SpecError` at the value (or, with ``key``, the key) at ``path``."""
        place = self.key_places.get(tuple(path)) if key else None
        place = place or self.place(path)
        return SpecError(f"{format_path(path)}: {message}" if path else message, self.path,
                         place.line, place.column, self.text)

    def origin(self, path: Path) -> Origin:
        """Where the text of the expression stored at ``path`` starts, for the expression parser."""
        place = self.place(path)
        line, column = place.line, place.column
        if place.style in ("'", '"'):
            column += 1
        elif place.style in ("|", ">"):
            # block scalars start on the next line; their indentation is the column of the text
            line += 1
            lines = self.text.splitlines()
            if line <= len(lines):
                body = lines[line - 1]
                column = len(body) - len(body.lstrip()) + 1
        return Origin(self.path, line, column, self.text)


def format_path(path: Path) -> str:
    """A key path as people write it.

    Examples
    --------
    >>> format_path(("edges", "look at", "templates", 0, "s"))
    'edges.look at.templates[0].s'
    """
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


class _Loader(yaml.SafeLoader):
    pass


def load_document(text: str, path: str = "<spec>") -> Document:
    """Parse YAML text into a :class:`Document`; YAML errors become :class:`SpecError`.

    Examples
    --------
    >>> doc = load_document("a:\\n  b: [1, 'x']\\n")
    >>> doc.data
    {'a': {'b': [1, 'x']}}
    >>> doc.place(("a", "b", 1))
    Place(line=2, column=10, style="'")
    """
    try:
        root = yaml.compose(text, Loader=_Loader)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        problem = error.problem or error.context or "invalid YAML"
        line, column = (mark.line + 1, mark.column + 1) if mark else (0, 0)
        raise SpecError(f"invalid YAML: {problem}", path, line, column, text) from None
    except yaml.YAMLError as error:
        raise SpecError(f"invalid YAML: {error}", path) from None
    document = Document(path, text, None)
    document.data = {} if root is None else _convert(root, (), document)
    return document


def _convert(node: yaml.Node, path: Path, document: Document):
    mark = node.start_mark
    document.places[path] = Place(mark.line + 1, mark.column + 1, getattr(node, "style", None))
    if isinstance(node, yaml.MappingNode):
        result = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                raise SpecError("mapping keys must be plain text", document.path,
                                key_node.start_mark.line + 1, key_node.start_mark.column + 1,
                                document.text)
            # keys are names: keep their text, so that YAML 1.1 does not turn `on:` into True
            key = str(key_node.value)
            if key in result:
                raise SpecError(f"{format_path(path + (key,)) }: duplicate key {key!r}", document.path,
                                key_node.start_mark.line + 1, key_node.start_mark.column + 1,
                                document.text)
            document.key_places[path + (key,)] = Place(key_node.start_mark.line + 1,
                                                       key_node.start_mark.column + 1)
            result[key] = _convert(value_node, path + (key,), document)
        return result
    if isinstance(node, yaml.SequenceNode):
        return [_convert(item, path + (i,), document) for i, item in enumerate(node.value)]
    return _scalar(node, document)


def _scalar(node: yaml.ScalarNode, document: Document):
    loader = _Loader("")
    try:
        return loader.construct_object(node, deep=True)
    except yaml.constructor.ConstructorError as error:
        mark = node.start_mark
        raise SpecError(f"invalid YAML value: {error.problem}", document.path, mark.line + 1,
                        mark.column + 1, document.text) from None
    finally:
        loader.dispose()
