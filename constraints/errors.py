"""Errors raised while compiling keyframe descriptions against a spec."""

from snippet.errors import UserError


class CompileError(UserError):
    """A keyframe description that does not fit the spec (unknown category, impossible edge).

    ``where`` is the JSON path of the problem inside the keyframe file (``$.keyframes[2].nodes[0]``).
    """

    def __init__(self, message: str, where: str = "$"):
        self.where = where
        self.message = message
        super().__init__(f"{where}: {message}")
