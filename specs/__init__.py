"""The venue specs shipped with activity-snippets (package data: ``*.yaml``), found by :mod:`snippet.resources`."""
