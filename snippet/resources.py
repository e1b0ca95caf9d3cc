"""What the project ships: venue specs, reference problems, example scenes and the default generator models.

One locator for every command and library function that defaults to a shipped file. It finds them with
:mod:`importlib.resources`, so the same code works in a source checkout, an editable install and a plain
``pip install .``: the specs are the package data of ``specs`` (``specs/*.yaml``), the reference problems
and scenes of ``examples`` (``examples/*.json``, ``examples/scenes/*.json``), the models of ``generator``
(``generator/models/*.pt``). The packages are named, never imported here: this module is part of the
ground and imports nothing else of the project.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import yaml

from snippet.errors import UserError

SPECS = "specs"  # the package whose data is the shipped venue specs
EXAMPLES = "examples"  # the reference problems, and the example real scenes under scenes/
MODELS = ("generator", "models")  # (package, folder) of the default generator checkpoints


def _folder(package: str, *parts: str) -> Path:
    """The folder of a shipped package's data on disk (every shipped package is a plain folder)."""
    return Path(str(resources.files(package).joinpath(*parts)))


def specs_folder() -> Path:
    """The folder of the shipped venue specs.

    >>> (specs_folder() / "restaurant.yaml").is_file()
    True
    """
    return _folder(SPECS)


def examples_folder() -> Path:
    """The folder of the shipped reference problems (``*.json``) and example scenes (``scenes/*.json``)."""
    return _folder(EXAMPLES)


def models_folder() -> Path:
    """The folder of the default generator models."""
    return _folder(*MODELS)


def shipped_models() -> list[Path]:
    """The default models shipped with the package (``generator/models/*.pt``), sorted.

    >>> [p.name for p in shipped_models()]
    ['kitchen.pt', 'venues.pt']
    """
    return sorted(models_folder().glob("*.pt"))


def shipped_root() -> Path:
    """The folder that holds the shipped packages: the checkout in a source or editable install,
    ``site-packages`` in a plain one. Shipped files are shown relative to it (``specs/restaurant.yaml``)."""
    return specs_folder().parent


def shown_path(path: str | Path) -> str:
    """A path as reports show it: relative to :func:`shipped_root` for a shipped file (the same on any
    machine and in any install), as given otherwise.

    >>> shown_path(specs_folder() / "kitchen.yaml")
    'specs/kitchen.yaml'
    >>> shown_path("/elsewhere/my-venue.yaml")
    '/elsewhere/my-venue.yaml'
    """
    resolved = Path(path).resolve()
    try:
        return resolved.relative_to(shipped_root().resolve()).as_posix()
    except ValueError:
        return str(path)


# libyaml's parser where PyYAML has it: the same data, a tenth of the time (every run reads every shipped spec)
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_VENUES: dict[tuple, dict[str, Path]] = {}  # each folder's answer, kept while none of its files changes


def _shipped(folder: Path) -> dict[str, Path]:
    paths = sorted(folder.glob("*.yaml"))
    key = (str(folder), *((p.name, *_stamp(p)) for p in paths))
    if key in _VENUES:
        return dict(_VENUES[key])
    specs: dict[str, Path] = {}
    for path in paths:
        try:
            data = yaml.load(path.read_text(encoding="utf-8"), Loader=_LOADER) or {}
            venue = data.get("venue") if isinstance(data, dict) else None
        except (OSError, yaml.YAMLError, UnicodeDecodeError):
            continue  # a broken shipped spec is reported by load_spec when someone asks for it by path
        if isinstance(venue, str):
            specs.setdefault(venue, path)  # the first file (by name) of a venue wins
    _VENUES[key] = specs
    return dict(specs)


def _stamp(path: Path) -> tuple[int | None, int | None]:
    try:
        info = path.stat()
    except OSError:
        return None, None
    return info.st_mtime_ns, info.st_size


def shipped_specs(folder: Path | None = None) -> dict[str, Path]:
    """Venue name -> the shipped spec file, for every spec in ``specs/`` (or in ``folder``).

    >>> shipped_specs()["restaurant"].name
    'restaurant.yaml'
    """
    return _shipped(Path(folder) if folder is not None else specs_folder())


def known_venues(folder: Path | None = None) -> list[str]:
    """The venues with a shipped spec, sorted.

    >>> "restaurant" in known_venues() and "kitchen" in known_venues()
    True
    """
    return sorted(shipped_specs(folder))


def shipped_spec(venue: str, folder: Path | None = None) -> Path:
    """The shipped spec file of a venue; an unknown venue is a :class:`UserError` listing the valid ones.

    >>> shipped_spec("barber shop").name
    'barber.yaml'
    >>> shipped_spec("moon base")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    snippet.errors.UserError: no shipped spec for venue 'moon base'; known venues: barber shop, kitchen, ...
    """
    specs = shipped_specs(folder)
    if venue not in specs:
        raise UserError(f"no shipped spec for venue {venue!r}; known venues: {', '.join(sorted(specs))}"
                        " (or give your own spec file)")
    return specs[venue]


@dataclass(frozen=True)
class ReferenceProblem:
    """A shipped reference problem: an example keyframe file and the shipped spec of its venue."""

    name: str  # the file's stem: "take-orders"
    label: str
    venue: str
    keyframes: Path
    spec: Path


def reference_problems() -> list[ReferenceProblem]:
    """Every example keyframe file whose venue has a shipped spec, sorted by name: one place that the tests
    and the benchmarks both read, so every backend runs the same suite.

    >>> names = [p.name for p in reference_problems()]
    >>> "take-orders" in names
    True
    """
    specs = shipped_specs()
    out = []
    for path in sorted(examples_folder().glob("*.json")):
        data = json.loads(path.read_text(encoding="utf-8"))
        spec = specs.get(data.get("venue"))
        if data.get("format") == "activity-snippets/snippet" and spec is not None:
            out.append(ReferenceProblem(path.stem, data["label"], data["venue"], path, spec))
    return out
