"""Read YAML while remembering where every value came from.

PyYAML's composer keeps a start mark on every node; we turn the node tree into plain Python data
and keep a table from each value's key path (``("edges", "hold", "templates", 0, "D")``) to its
line, column and scalar style, so later passes can report ``file:line:col``.
"""

from __future__ import annotations

import math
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
    spans: dict[Path, tuple[int, int]] = field(default_factory=dict)  # scalars: start and end index in text
    # a merged document (a spec that ``extends`` another): the document and key path each entry came from, by
    # the entry's path here; a path under none of them is the extending file's own (``own``), at the same path
    sources: dict[Path, tuple[Document, Path]] = field(default_factory=dict)
    own: Document | None = None

    def locate(self, path: Path) -> tuple[Document, Path]:
        """The file's document a value at ``path`` was written in, and its key path there.

        Examples
        --------
        >>> base = load_document("implicit: [{name: a}]\\n", "base.yaml")
        >>> own = load_document("implicit: [{name: b}]\\n", "own.yaml")
        >>> sources = {("implicit", 0): (base, ("implicit", 0)), ("implicit", 1): (own, ("implicit", 0))}
        >>> merged = Document("own.yaml", own.text, {"implicit": [{"name": "a"}, {"name": "b"}]}, own=own,
        ...                   sources=sources)
        >>> [(doc.path, where) for doc, where in map(merged.locate, [("implicit", 1, "name"), ("implicit", 0)])]
        [('own.yaml', ('implicit', 0, 'name')), ('base.yaml', ('implicit', 0))]
        """
        path = tuple(path)
        for n in range(len(path), 0, -1):
            found = self.sources.get(path[:n])
            if found is not None:
                document, prefix = found
                return document.locate(prefix + path[n:])
        return (self.own.locate(path) if self.own is not None else (self, path))

    def place(self, path: Path) -> Place:
        """The place of the value at ``path``, or of its closest enclosing value."""
        document, path = self.locate(path)
        if document is not self:
            return document.place(path)
        while path and path not in self.places:
            path = path[:-1]
        return self.places.get(path, Place(1, 1))

    def error(self, path: Path, message: str, *, key: bool = False) -> SpecError:
        """A :class:`SpecError` at the value (or, with ``key``, the key) at ``path``."""
        document, path = self.locate(path)
        if document is not self:
            return document.error(path, message, key=key)
        place = self.key_places.get(tuple(path)) if key else None
        place = place or self.place(path)
        return SpecError(f"{format_path(path)}: {message}" if path else message, self.path,
                         place.line, place.column, self.text)

    def origin(self, path: Path) -> Origin:
        """Where the text of the expression stored at ``path`` starts, for the expression parser.

        The origin also maps every character of the value back to the file, so that positions stay
        right inside quoted scalars, block scalars (``|``, ``>``) and plain scalars folded over lines.

        Examples
        --------
        >>> doc = load_document("d: |\\n  dist(u.position,\\n       v.position)\\n")
        >>> origin = doc.origin(("d",))
        >>> origin.at(2, 6, offset=doc.data["d"].index("v."))
        (3, 8)
        """
        document, path = self.locate(path)
        if document is not self:
            return document.origin(path)
        place = self.place(path)
        value = _lookup(self.data, path)
        positions = None
        if isinstance(value, str) and path in self.spans:
            positions = _value_positions(self.text, *self.spans[path], place, value)
        line, column = place.line, place.column
        if positions:
            line, column = positions[0]
        elif place.style in ("'", '"'):
            column += 1
        return Origin(self.path, line, column, self.text, positions)


def _lookup(data, path: Path):
    for part in path:
        try:
            data = data[part]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def _advance(text: str, index: int, line: int, column: int, stop: int) -> tuple[int, int]:
    """Line and column of ``text[stop]`` given those of ``text[index]``, counting breaks as YAML does."""
    for k in range(index, stop):
        ch = text[k]
        if ch in "\n\x85\u2028\u2029" or (ch == "\r" and text[k + 1:k + 2] != "\n"):
            line, column = line + 1, 1
        elif ch != "\ufeff":
            column += 1
    return line, column


def _value_positions(text: str, start: int, end: int, place: Place, value: str) -> tuple[tuple[int, int], ...]:
    """The file position of each character of a scalar's value, plus one for the end of the value.

    Folding and block indentation only add or drop white space, so each visible character of the
    value is the next equal character of the scalar's source; white space takes the place just after
    the previous visible character. (An escape sequence in a double-quoted scalar is not found and
    keeps the previous place.)
    """
    index, line, column = start, place.line, place.column
    if place.style in ("'", '"'):
        skip = start + 1
    elif place.style in ("|", ">"):  # the text starts on the line after the header (`|`, `>-`, `|2 # ...`)
        breaks = [k for k in (text.find(c, start, end) for c in "\n\r\x85\u2028\u2029") if k >= 0]
        skip = min(breaks) + 1 if breaks else start
    else:
        skip = start
    line, column = _advance(text, index, line, column, skip)
    index = skip
    positions = []
    for ch in value:
        if not ch.isspace():
            found = text.find(ch, index, end)
            if found >= 0:
                line, column = _advance(text, index, line, column, found)
                positions.append((line, column))
                index, column = found + 1, column + 1
                continue
        positions.append((line, column))
    positions.append((line, column))
    return tuple(positions)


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


_FastLoader = getattr(yaml, "CSafeLoader", None)  # libyaml's parser, where PyYAML was built with it


def _compose(text: str):
    """The YAML node tree of ``text``: libyaml's parser first (a tenth of the time: a 400-category spec's
    text took 1.0 s in PyYAML's pure-Python parser, 0.12 s in libyaml's), PyYAML's own where libyaml is
    missing, the text has a byte order mark (libyaml leaves it out of the marks' indices) or anything goes
    wrong, so that every error is PyYAML's, with its messages and places; both resolve the same tags and
    give the same marks (a plain scalar's style is '' in one and None in the other: Place keeps None)."""
    if _FastLoader is not None and "\ufeff" not in text:
        try:
            return yaml.compose(text, Loader=_FastLoader)
        except Exception:  # noqa: BLE001 - PyYAML's parser says what is wrong, below
            pass
    return yaml.compose(text, Loader=_Loader)


def _plain_problem(error: yaml.MarkedYAMLError, problem: str) -> str:
    """The parser's problem in words a spec's author acts on: indentation (the commonest YAML mistake, which
    PyYAML reports in its grammar's terms) says which column the entries of the enclosing block start at."""
    context = error.context_mark
    if problem.startswith("expected <block end>, but found") and context is not None and error.problem_mark:
        block = "list" if "sequence" in (error.context or "") else "mapping"
        return (f"bad indentation: this line starts at column {error.problem_mark.column + 1}, but the entries of the "
                f"{block} it is in (from line {context.line + 1}) start at column {context.column + 1}; YAML counts "
                "the spaces: line it up with them, or indent it under a key that ends with ':'")
    if problem == "mapping values are not allowed here":
        return ("a ':' where no key may start: a line indented deeper than the one above continues that line's "
                "value, so line this key up with the keys above it (or end the line above with ':' to nest it); "
                "a value that holds ': ' needs quotes")
    if problem == "found character '\\t' that cannot start any token":
        return "a tab: YAML indents with spaces only, never tabs"
    return problem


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
        root = _compose(text)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        problem = error.problem or error.context or "invalid YAML"
        line, column = (mark.line + 1, mark.column + 1) if mark else (0, 0)
        raise SpecError(f"invalid YAML: {_plain_problem(error, problem)}", path, line, column, text) from None
    except yaml.reader.ReaderError as error:  # a character YAML does not allow, such as a control character
        line, column = _advance(text, 0, 1, 1, min(error.position, len(text)))
        code = error.character if isinstance(error.character, int) else ord(error.character)
        raise SpecError(f"invalid YAML: the character {chr(code)!r} (U+{code:04X}) is not allowed", path, line,
                        column, text) from None
    except yaml.YAMLError as error:
        raise SpecError(f"invalid YAML: {error}", path) from None
    except RecursionError:
        raise SpecError(f"invalid YAML: nested more deeply than {MAX_DEPTH} levels", path) from None
    document = Document(path, text, None)
    document.data = {} if root is None else _convert(root, (), document, _Budget())
    return document


MAX_DEPTH = 100  # no spec needs more; it keeps aliases and deep nesting from exhausting the stack
MAX_NUMBER = 1e6  # a spec's sizes, angles, weights and rates: a room of 1e308 m would overflow the solver
MAX_INT_DIGITS = 40  # as snippet.guard's for JSON: no spec number needs more
MAX_VALUES = 200_000  # aliases can expand exponentially ("billion laughs"); a real spec has a few thousand


class _Budget:
    def __init__(self):
        self.values = 0
        self.open: set[int] = set()  # ids of the collections being converted, to catch recursive aliases


def _convert_error(node: yaml.Node, document: Document, message: str) -> SpecError:
    mark = node.start_mark
    return SpecError(message, document.path, mark.line + 1, mark.column + 1, document.text)


def _convert(node: yaml.Node, path: Path, document: Document, budget: _Budget):
    mark = node.start_mark
    document.places[path] = Place(mark.line + 1, mark.column + 1, getattr(node, "style", None) or None)
    budget.values += 1
    if budget.values > MAX_VALUES:
        raise _convert_error(node, document, f"the spec holds more than {MAX_VALUES} values (aliases that "
                             "expand too far?)")
    if len(path) > MAX_DEPTH:
        raise _convert_error(node, document, f"values nested more deeply than {MAX_DEPTH} levels")
    if isinstance(node, yaml.ScalarNode):
        document.spans[path] = (mark.index, node.end_mark.index)
        return _scalar(node, document)
    if id(node) in budget.open:
        raise _convert_error(node, document, "an alias refers to a value that contains it")
    budget.open.add(id(node))
    try:
        if isinstance(node, yaml.MappingNode):
            result = {}
            for key_node, value_node in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    raise _convert_error(key_node, document, "mapping keys must be plain text")
                # keys are names: keep their text, so that YAML 1.1 does not turn `on:` into True
                key = str(key_node.value)
                if key in result:
                    raise _convert_error(key_node, document, f"{format_path(path + (key,))}: duplicate key {key!r}")
                document.key_places[path + (key,)] = Place(key_node.start_mark.line + 1,
                                                           key_node.start_mark.column + 1)
                result[key] = _convert(value_node, path + (key,), document, budget)
            return result
        return [_convert(item, path + (i,), document, budget) for i, item in enumerate(node.value)]
    finally:
        budget.open.discard(id(node))


def _scalar(node: yaml.ScalarNode, document: Document):
    digits = sum(c.isdigit() for c in node.value) if node.tag.endswith(":int") else 0
    if digits > MAX_INT_DIGITS:  # int() of it would refuse (or take quadratic time), before any message
        raise _convert_error(node, document, f"the number {node.value[:20]}... is too large")
    loader = _Loader("")
    try:
        value = loader.construct_object(node, deep=True)
    except yaml.constructor.ConstructorError as error:
        raise _convert_error(node, document, f"invalid YAML value: {error.problem}") from None
    finally:
        loader.dispose()
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 1e300:
        raise _convert_error(node, document, f"the number {node.value[:20]}... is too large")
    if isinstance(value, float) and not math.isfinite(value):
        raise _convert_error(node, document, f"{node.value!r}: numbers must be finite")
    if isinstance(value, int | float) and not isinstance(value, bool) and abs(value) > MAX_NUMBER:
        raise _convert_error(node, document, f"the number {node.value[:24]} is beyond ±{MAX_NUMBER:g} (metres, "
                             "radians, weights and counts of a spec are all far smaller)")
    return value
