"""Plain-text formatting shared by every command's output."""

from __future__ import annotations


def format_table(header: list[str], rows: list[list[str]]) -> str:
    """A plain-text table with aligned columns.

    >>> print(format_table(["a", "bb"], [["xyz", "1"]]))
    a    bb
    ---  --
    xyz  1
    """
    widths = [max(len(str(cell)) for cell in column) for column in zip(header, *rows, strict=True)]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
             for row in [header, ["-" * w for w in widths], *rows]]
    return "\n".join(lines)
