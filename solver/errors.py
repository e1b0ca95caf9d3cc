"""Errors of the solver: only a user's mistake (a bad backend name or option) is an error here.
An unsatisfiable constraint set is not: it gets a best-effort result and a report."""

from snippet.errors import UserError


class SolverError(UserError):
    """A bad solver request: unknown backend, invalid option value."""
