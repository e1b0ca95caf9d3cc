"""Errors raised while compiling keyframe descriptions against a spec."""

from snippet.errors import UserError


class CompileError(UserError):
    """A keyframe description that does not fit the spec (unknown category, impossible edge).

    ``where`` is the JSON path of the problem inside the keyframe file (``$.keyframes[2].nodes[0]``; an edge's
    with its ends and category, ``$.keyframes[2].edges[5] (waiter-1 -> table-2, 'hold')``). ``edge`` is that
    edge as ``(keyframe, source, target, category)``, so that a reader of the file can name the entry as written
    (:func:`snippet.io.edge_place`: the index of ``where`` is the edge's place in the keyframe's own order).
    """

    def __init__(self, message: str, where: str = "$", edge: tuple[int, str, str, str] | None = None):
        self.where = where
        self.message = message
        self.edge = edge
        super().__init__(f"{where}: {message}")


def edge_where(frame, k: int, source: str, target: str, category: str) -> tuple[str, tuple[int, str, str, str]]:
    """``($.keyframes[k].edges[j] (source -> target, 'category'), edge)`` for :class:`CompileError`: ``j`` is
    the edge's place among ``frame.edges`` (the order in which the project writes a keyframe's edges)."""
    j = next((j for j, e in enumerate(frame.edges) if e.source == source and e.target == target), None)
    index = f"[{j}]" if j is not None else ""
    return f"$.keyframes[{k}].edges{index} ({source} -> {target}, {category!r})", (k, source, target, category)
