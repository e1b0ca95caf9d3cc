"""Errors of the spec language."""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable

from snippet.errors import UserError

_LINE_BREAK = re.compile("\r\n|[\n\r\x85\u2028\u2029]")


class SpecError(UserError):
    """A problem in a venue spec, with its place: ``file:line:col: message``, the line and a caret.

    Attributes
    ----------
    path, line, column:
        Where the problem is (1-based line and column); ``line`` is 0 when unknown.
    message:
        What is wrong, and what would be right.
    """

    def __init__(self, message: str, path: str = "<spec>", line: int = 0, column: int = 0,
                 source: str | None = None):
        self.message = message
        self.path = path
        self.line = line
        self.column = column
        self.source = source
        super().__init__(self._render())

    def _render(self) -> str:
        if not self.line:
            return f"{self.path}: {self.message}"
        head = f"{self.path}:{self.line}:{self.column}: {self.message}"
        if self.source is None:
            return head
        lines = _LINE_BREAK.split(self.source)  # YAML's line breaks, not all of str.splitlines()
        if not 0 < self.line <= len(lines):
            return head
        text = lines[self.line - 1].rstrip("\n").expandtabs(1)
        column = max(self.column - 1, 0)
        if len(text) > 1000:  # a line of thousands of characters (a hostile one): the 160 around the place
            start = max(0, min(column - 40, len(text) - 160))
            text, column = text[start:start + 160], column - start
        caret = " " * column + "^"
        return f"{head}\n    {text}\n    {caret}"


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """A hint naming the closest valid choices, or listing them all when none is close.

    Examples
    --------
    >>> did_you_mean("furnture", ["character", "furniture", "item"])
    "did you mean 'furniture'?"
    >>> did_you_mean("xyz", ["a", "b"])
    "valid: 'a', 'b'"
    """
    choices = sorted(set(choices))
    close = difflib.get_close_matches(word, choices, n=3, cutoff=0.6)
    if close:
        return "did you mean " + " or ".join(repr(c) for c in close) + "?"
    shown = ", ".join(repr(c) for c in choices[:12])
    return "valid: " + shown + (", ..." if len(choices) > 12 else "")
