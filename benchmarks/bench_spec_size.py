"""Benchmark: how long loading and checking a venue spec takes as its vocabulary grows (issue 14).

A spec is generated for each size, from 10 to 400 node categories, with 30 edge categories (20 interactions
with position, orientation and attachment templates under ``when`` conditions on kinds, roles and names, 10
statuses), side, region and surface rules and implicit rules: the shape of a translated household benchmark
(343 categories took 19 s before the type check grouped the category pairs). Each is parsed from text with
:func:`dsl.spec.parse_spec` — layout, expressions, the type check of every template for every category pair
it may apply to, the rules — best of ``--repeats`` runs. Run with ``make bench-spec-size``; the figures go to
``benchmarks/results/spec_size.json``. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from dsl.spec import parse_spec  # noqa: E402

SIZES = (10, 25, 50, 100, 200, 300, 400)
INTERACTIONS = 20
STATUSES = 10

# the interactions: (name, when, templates); every tenth category of a kind gets one of the roles below
TEMPLATES = {
    "on the side of": ("u is character and v is furniture", [
        "{kind: position, D: 0.4, d: 'dist(u.position, nearest(v.boundary, u.position))'}",
        "{kind: orientation, s: 'dot(u.forward, -normal(v.boundary, u.position))'}"]),
    "look at": ("u is character", ["{kind: orientation, s: 'dot(u.head_forward, dir(u.head, v.position))'}"]),
    "talk to": ("u is character and v is character", [
        "{kind: position, D: 1.5, d: 'dist(u.position, v.position)'}",
        "{kind: orientation, s: 'dot(u.head_forward, dir(u.head, v.head))'}"]),
    "hold": ("u is character and v is item", ["{kind: attachment, parent: u, anchor: hand}"]),
    "above": ("u is item and v is surface", [
        "{kind: attachment, parent: v, anchor: top, free: true}",
        "{kind: position, D: 0.0, d: 'dist(u.position, v.top)'}"]),
    "sit on": ("u is character and v is seating", [
        "{kind: attachment, parent: v, anchor: seat}",
        "{kind: orientation, auxiliary: true, s: 'dot(u.forward, v.forward)'}"]),
    "in contact with": (None, ["{kind: position, D: 'u.radius + v.radius', d: 'dist(u.position, v.position)'}"]),
    "next to": ("u is item and v is item", ["{kind: position, D: 0.3, d: 'dist(u.position, v.position)'}"]),
    "in front of": ("v is furniture", [
        "{kind: position, D: 0.5, d: 'dist(u.position, nearest(v.side(front), u.position))', "
        "when: v is furniture}"]),
    "face": ("u is character", ["{kind: orientation, s: 'dot(u.forward, dir(u.position, v.position))'}"]),
}


def make_spec(n: int) -> str:
    """The text of a venue spec with ``n`` node categories and 30 edge categories."""
    characters = max(2, n // 10)
    furniture = max(3, (n - characters) * 3 // 10)
    items = n - characters - furniture
    lines = ["format: activity-snippets/spec", "version: 1", f"venue: generated {n}",
             "room: {size: [12.0, 10.0]}", "nodes:"]
    for i in range(characters):
        roles = "[staff]" if i % 3 == 0 else "[guest]"
        lines.append(f"  person {i}: {{kind: character, roles: {roles}}}")
    for i in range(furniture):
        roles = ["surface"] if i % 2 == 0 else []
        roles += ["seating"] if i % 5 == 1 else []
        extra = ", tops: {top: {height: 0.75}}" if "surface" in roles else ""
        extra += ", seat: {height: 0.45}" if "seating" in roles else ""
        size = f"[{0.4 + 0.01 * (i % 40):.2f}, {0.5 + 0.02 * (i % 30):.2f}]"
        lines.append(f"  furniture {i}: {{kind: furniture, roles: [{', '.join(roles)}], footprint: {{box: {size}}}, "
                     f"bands: [{{from: 0.0, to: 0.75}}]{extra}}}")
    for i in range(items):
        circle, box = f"{{circle: {0.03 + 0.001 * (i % 50):.3f}}}", f"{{box: [0.1, {0.05 + 0.01 * (i % 9):.2f}]}}"
        shape = circle if i % 2 else box
        roles = "[graspable]" if i % 4 else "[food]"
        lines.append(f"  item {i}: {{kind: item, roles: {roles}, footprint: {shape}, bands: [{{from: 0.0, to: 0.1}}]}}")
    lines.append("edges:")
    names = list(TEMPLATES)
    for j in range(INTERACTIONS):
        base = names[j % len(names)]
        name = base if j < len(names) else f"{base} {j // len(names) + 1}"
        when, templates = TEMPLATES[base]
        lines.append(f"  {name}:")
        lines.append(f"    reverse: {name} (reverse)")
        if when:
            lines.append(f"    when: {when}")
        lines.append("    templates:")
        lines += [f"      - {t}" for t in templates]
    for j in range(STATUSES):
        lines.append(f"  status {j}: {{self: true}}")
    lines += ["rules:", "  sides:",
              "    - {edges: [on the side of], when: u is staff and v is surface, side: back}",
              "    - {edges: [on the side of], when: u is guest and v is surface, side: front}",
              "  regions:", "    - {edges: [look at, look at 2], when: v is character, point: head}",
              "  surfaces:", "    - {when: u is food, on: [surface]}",
              "implicit:",
              "  - {name: just put down, when: u is character and had(hold) and not has(hold), add: in contact with}",
              "  - {name: about to pick up, when: u is character and will(hold) and not has(hold), "
              "add: in contact with}"]
    return "\n".join(lines) + "\n"


def measure(n: int, repeats: int) -> dict:
    text = make_spec(n)
    seconds = []
    for _ in range(repeats):
        started = time.perf_counter()
        spec = parse_spec(text, f"generated-{n}.yaml")
        seconds.append(time.perf_counter() - started)
    return {"node_categories": len(spec.categories), "edge_categories": len(spec.edges),
            "templates": len(spec.templates), "lines": text.count("\n"), "seconds": round(min(seconds), 4),
            "seconds_all": [round(s, 4) for s in seconds]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "spec_size.json"))
    args = parser.parse_args(argv)
    parse_spec(make_spec(10), "warm-up.yaml")  # the grammar and the schema, built once per process
    rows = []
    print(f"{'node categories':>15} {'edge categories':>15} {'templates':>9} {'seconds':>8}")
    for n in args.sizes:
        row = measure(n, args.repeats)
        rows.append(row)
        print(f"{row['node_categories']:>15} {row['edge_categories']:>15} {row['templates']:>9} {row['seconds']:>8.3f}",
              flush=True)
    result = {"benchmark": "spec size: parse_spec (load and check) per vocabulary size",
              "repeats": args.repeats, "python": platform.python_version(), "machine": platform.machine(),
              "rows": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
