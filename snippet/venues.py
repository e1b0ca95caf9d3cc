"""The venues the project ships a spec for: ``specs/*.yaml``, matched by their ``venue:`` field.

One place for the commands that default a spec from a snippet's venue (``snippet render``,
``snippet run``) and for the reference problems (:mod:`snippet.examples`).
"""

from __future__ import annotations

from pathlib import Path

import yaml

from snippet.errors import UserError

ROOT = Path(__file__).resolve().parent.parent


def _shipped(root: Path) -> dict[str, Path]:
    specs: dict[str, Path] = {}
    for path in sorted((root / "specs").glob("*.yaml")):
        try:
            venue = (yaml.safe_load(path.read_text(encoding="utf-8")) or {}).get("venue")
        except (OSError, yaml.YAMLError):
            continue  # a broken shipped spec is reported by load_spec when someone asks for it by path
        if isinstance(venue, str):
            specs.setdefault(venue, path)  # the first file (by name) of a venue wins
    return specs


def shipped_specs(root: Path = ROOT) -> dict[str, Path]:
    """Venue name -> the shipped spec file, for every spec in ``specs/``.

    >>> shipped_specs()["restaurant"].name
    'restaurant.yaml'
    """
    return dict(_shipped(Path(root)))


def known_venues(root: Path = ROOT) -> list[str]:
    """The venues with a shipped spec, sorted.

    >>> "restaurant" in known_venues() and "kitchen" in known_venues()
    True
    """
    return sorted(_shipped(Path(root)))


def shipped_spec(venue: str, root: Path = ROOT) -> Path:
    """The shipped spec file of a venue; an unknown venue is a :class:`UserError` listing the valid ones.

    >>> shipped_spec("barber shop").name
    'barber.yaml'
    >>> shipped_spec("moon base")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    snippet.errors.UserError: no shipped spec for venue 'moon base'; known venues: barber shop, kitchen, ...
    """
    specs = _shipped(Path(root))
    if venue not in specs:
        raise UserError(f"no shipped spec for venue {venue!r}; known venues: {', '.join(sorted(specs))}"
                        " (or pass --spec SPEC.yaml)")
    return specs[venue]
