"""Errors of the generator package: every one is a :class:`snippet.errors.UserError` (exit code 2 at the CLI)."""

from snippet.errors import DataError, UserError


class DatasetError(DataError):
    """A dataset file (JSON Lines) that does not follow ``schemas/dataset.schema.json``."""


class SourceError(DataError):
    """Raw data that cannot be converted: a corrupt or foreign pickle, a file that is not MOMA."""


class MissingPackageError(SourceError):
    """A source whose data ships in a package that is not installed (``overcooked-ai``)."""


class CheckpointError(DataError):
    """A model file that is not a generator checkpoint of this version: truncated, foreign, or another version."""


class GenerationError(UserError):
    """A generation request the model cannot serve: an unknown label, a partial graph it cannot complete."""


class TrainingError(UserError):
    """A training that cannot go on: its loss or weights went non-finite (a learning rate too large)."""
