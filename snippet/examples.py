"""The shipped reference problems: ``examples/*.json``, each paired with the spec in ``specs/`` of its venue.

One place that the tests and the benchmarks both read, so every backend runs the same suite.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from snippet.venues import shipped_specs

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class ReferenceProblem:
    name: str  # the file's stem: "take-orders"
    label: str
    venue: str
    keyframes: Path
    spec: Path


def reference_problems(root: Path = ROOT) -> list[ReferenceProblem]:
    """Every example keyframe file whose venue has a shipped spec, sorted by name.

    >>> names = [p.name for p in reference_problems()]
    >>> "take-orders" in names
    True
    """
    specs = shipped_specs(root)
    out = []
    for path in sorted((root / "examples").glob("*.json")):
        data = json.loads(path.read_text(encoding="utf-8"))
        spec = specs.get(data.get("venue"))
        if data.get("format") == "activity-snippets/snippet" and spec is not None:
            out.append(ReferenceProblem(path.stem, data["label"], data["venue"], path, spec))
    return out
