"""The import layers of docs/architecture.md, read from that page and checked against every module's imports.

Every ``import`` and ``from ... import`` of every module of the project's packages counts: at the top of the
file, inside functions, under ``if TYPE_CHECKING:``. A package may import only what the page's table allows,
and neither the packages nor the modules may import each other in a cycle.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "architecture.md"


def allowed_imports(page: str) -> dict[str, set[str]]:
    """The page's table of layers: package -> the project packages it may import.

    >>> {package: sorted(may) for package, may in allowed_imports("| `a/` | x | nothing |\\n| `b/` | y | a |\\n"
    ...                                                                  "| `c/` | z | a, b |").items()}
    {'a': [], 'b': ['a'], 'c': ['a', 'b']}
    >>> allowed_imports("| `a/` | x | nothing |\\n| `z/` | y | anything |")["z"]
    {'a'}
    """
    rows = re.findall(r"^\| `(\w+)/` \|[^|\n]*\| ([^|\n]+) \|$", page, flags=re.M)
    table = {package: {p.strip() for p in may.split(",")} for package, may in rows}
    everything = set(table)
    out = {}
    for package, may in table.items():
        if may == {"nothing"}:
            out[package] = set()
        elif may == {"anything"}:
            out[package] = everything - {package}
        else:
            out[package] = may
    return out


LAYERS = allowed_imports(PAGE.read_text(encoding="utf-8"))


def modules() -> dict[str, Path]:
    """Every module of the project's packages: dotted name -> file."""
    out = {}
    for package in LAYERS:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def imported(name: str, path: Path, known: set[str]) -> list[tuple[str, int]]:
    """The project modules ``name`` imports, each with its line: ``from a.b import c`` names ``a.b.c`` where that
    is a module, else ``a.b``; relative imports are resolved against the module's package."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package[:len(package) - node.level + 1] + ([node.module] if node.module else []))
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base for alias in node.names]
        else:
            continue
        for target in targets:
            if target.split(".")[0] in LAYERS:
                while target not in known and "." in target:
                    target = target.rsplit(".", 1)[0]
                out.append((target, node.lineno))
    return out


MODULES = modules()
IMPORTS = {name: imported(name, path, set(MODULES)) for name, path in MODULES.items()}


def test_the_page_names_every_package_and_the_ground_first():
    assert {"snippet", "dsl", "constraints", "solver", "generator", "app"} <= set(LAYERS)
    assert LAYERS["snippet"] == set()
    assert all(package not in may for package, may in LAYERS.items())


def test_every_import_follows_the_layers():
    wrong = [f"{MODULES[name].relative_to(ROOT)}:{line}: {name} imports {target}"
             f" ({name.split('.')[0]} may import {', '.join(sorted(LAYERS[name.split('.')[0]])) or 'nothing'})"
             for name, targets in IMPORTS.items() for target, line in targets
             if target.split(".")[0] != name.split(".")[0] and target.split(".")[0] not in LAYERS[name.split(".")[0]]]
    assert not wrong, "\n".join(wrong)


def test_no_package_cycles():
    graph = nx.DiGraph()
    graph.add_nodes_from(LAYERS)
    graph.add_edges_from((name.split(".")[0], target.split(".")[0]) for name, targets in IMPORTS.items()
                         for target, _ in targets if target.split(".")[0] != name.split(".")[0])
    assert list(nx.simple_cycles(graph)) == []


def test_no_module_cycles():
    graph = nx.DiGraph()
    graph.add_nodes_from(MODULES)
    for name, targets in IMPORTS.items():
        for target, _ in targets:
            # a package's __init__ is imported by each of its modules: only explicit imports of it count
            if target != name and not name.startswith(target + "."):
                graph.add_edge(name, target)
    cycles = [" -> ".join([*c, c[0]]) for c in nx.simple_cycles(graph)]
    assert cycles == [], "\n".join(cycles)


@pytest.mark.parametrize("source, expected", [
    ("import app.cli", ["app.cli"]),
    ("from snippet import io", ["snippet.io"]),
    ("from snippet.io import dumps", ["snippet.io"]),
    ("def f():\n    from solver.pipeline import instantiate", ["solver.pipeline"]),
    ("from . import session", ["app.interactive.session"]),
    ("from ..export import gltf", ["app.export.gltf"]),
    ("import numpy", []),
])
def test_the_reader_sees_every_kind_of_import(tmp_path, source, expected):
    path = tmp_path / "play.py"
    path.write_text(source, encoding="utf-8")
    assert [t for t, _ in imported("app.interactive.play", path, set(MODULES))] == expected


def test_a_forbidden_import_is_found(tmp_path):
    path = tmp_path / "model.py"
    path.write_text("def f():\n    from app.run import draw_keyframes\n", encoding="utf-8")
    targets = imported("snippet.model", path, set(MODULES))
    assert targets == [("app.run", 2)] and "app" not in LAYERS["snippet"]
