"""activity-snippets: the shared data model, file formats, the ``snippet`` command line."""

__version__ = "0.1.0"
