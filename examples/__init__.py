"""The reference problems (``*.json``) and example real scenes (``scenes/*.json``) shipped with activity-snippets,
found by :mod:`snippet.resources`; ``make_examples.py`` writes the reference problems."""
