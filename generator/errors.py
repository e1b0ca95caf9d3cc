"""Errors of the generator package: every one is a :class:`snippet.errors.DataError` (exit code 2 at the CLI)."""

from snippet.errors import DataError


class DatasetError(DataError):
    """A dataset file (JSON Lines) that does not follow ``schemas/dataset.schema.json``."""


class SourceError(DataError):
    """Raw data that cannot be converted: a corrupt or foreign pickle, a file that is not MOMA."""


class MissingPackageError(SourceError):
    """A source whose data ships in a package that is not installed (``overcooked-ai``)."""
