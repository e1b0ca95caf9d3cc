"""The root of every error a user can cause. The CLI turns these into one message and exit code 2."""


class UserError(Exception):
    """A mistake in the user's input: a spec, a data file, a command-line argument.

    ``str(error)`` is the complete message shown to the user.
    """


class DataError(UserError):
    """A malformed keyframe, snippet or dataset file."""
