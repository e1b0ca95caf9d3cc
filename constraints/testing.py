"""Unit-test a spec's constraints on hand-placed instances.

A spec author checks that a template means what they intended without running the solver:

>>> import math
>>> from constraints.testing import cost, place
>>> spec = "specs/restaurant.yaml"
>>> waiter = place("waiter", 0.0, 0.0, facing=0.0)             # at the origin, facing +x
>>> menu = place("menu", 1.0, 0.0, facing=math.pi)             # 1 m ahead, facing back at him
>>> cost(spec, "look at", waiter, menu)
0.0
>>> cost(spec, "look at", waiter, place("menu", -1.0, 0.0, facing=0.0))   # behind him, facing him
1.0
>>> costs(spec, "look at", waiter, menu)
{'orientation1': 0.0, 'orientation2': 0.0}

``cost`` sums the templates of one edge category that apply to the pair (position costs use the
template's λ unless ``lam`` is given); ``costs`` gives them one by one. Attachments are hard links,
not costs, and do not appear. A character placed ``lying_on=place("bed", ...)`` lies on that bed, where
its place to lie lays it (its lying body, head and hands: docs/spec-language.md, "Lying down"), linked to it
by the spec's edge that lays a character there. ``placement_costs`` gives the costs of the spec's placement
templates for one instance alone (a shelf with its back to a wall):

>>> placement_costs("specs/kitchen.yaml", place("oven", 0.0, 2.1 - 0.3, facing=-math.pi / 2))
{'back to a wall': 0.0, 'facing the room': 0.0, 'within the room': 0.0}
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from constraints.compiler import compile_constraints
from dsl.spec import Spec, load_spec
from snippet.model import Edge, KeyframeDescription, Node
from snippet.state import HEAD, YAW, X, Y, Z


@dataclass(frozen=True)
class Placed:
    """An instance placed by hand: category, position, body (or object) yaw, head yaw (relative); a character
    ``lying_on`` a bed lies where the bed's place to lie lays it."""

    category: str
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    facing: float = 0.0
    head: float = 0.0
    lying_on: Placed | None = None


def place(category: str, x: float = 0.0, y: float = 0.0, *, z: float = 0.0, facing: float = 0.0,
          head: float = 0.0, lying_on: Placed | None = None) -> Placed:
    """An instance of ``category`` at (x, y, z) facing ``facing`` radians from +x, head turned ``head``; with
    ``lying_on`` (a placed bed), lying on it instead, along it at its mattress (x, y, z and facing unused)."""
    if lying_on is not None and (x, y, z, facing) != (0.0, 0.0, 0.0, 0.0):
        raise ValueError("a character lying on a bed lies where the bed lays it: give the bed's place, not its own")
    return Placed(category, float(x), float(y), float(z), float(facing), float(head), lying_on)


def _pose(spec: Spec, placed: Placed) -> tuple[float, float, float, float, float]:
    """(x, y, z, yaw, head) of a placed instance: its own, or where its bed's place to lie lays it."""
    bed = placed.lying_on
    if bed is None:
        return placed.x, placed.y, placed.z, placed.facing, placed.head
    lie = spec.categories[bed.category].lie
    if lie is None:
        raise ValueError(f"{bed.category!r} has no place to lie ('lie')")
    c, s = np.cos(bed.facing), np.sin(bed.facing)
    return (bed.x + c * lie.offset[0] - s * lie.offset[1], bed.y + s * lie.offset[0] + c * lie.offset[1],
            bed.z + lie.height, bed.facing + lie.turn, placed.head)


def _lie_edge(spec: Spec, child: str, bed: str) -> Edge:
    """The edge that lays a ``child`` on a ``bed``: of the spec's first edge category with a ``lie`` attachment
    for the pair, in the direction its template's parent says."""
    cc, cb = spec.categories[child], spec.categories[bed]
    for edge in spec.edges.values():
        for template in edge.templates:
            if template.kind != "attachment" or template.anchor != "lie":
                continue
            u, v = (cc, cb) if template.parent == "v" else (cb, cc)
            if spec.condition(edge.when, u, v) is not False and spec.condition(template.when, u, v) is not False:
                ends = ("{id}", "{id} bed") if template.parent == "v" else ("{id} bed", "{id}")
                return Edge(*ends, frozenset({edge.name}))
    raise ValueError(f"no edge of the spec lays a {child!r} on a {bed!r} (an attachment with anchor: lie)")


@lru_cache(maxsize=32)
def _load(path: str) -> Spec:
    return load_spec(path)


def _spec(spec: Spec | str | Path) -> Spec:
    return spec if isinstance(spec, Spec) else _load(str(spec))


def costs(spec: Spec | str | Path, edge: str, u: Placed, v: Placed, *, lam: float | None = None) -> dict[str, float]:
    """Cost of each template of ``edge`` that applies to ``u -> v``, by template name."""
    spec = _spec(spec)
    if edge in spec.edges and spec.edges[edge].templates and \
            all(t.kind == "attachment" for t in spec.edges[edge].templates):
        raise ValueError(f"{edge!r} has only attachment templates: hard links for the solver, not costs")
    nodes, edges = [Node("u", u.category), Node("v", v.category)], [Edge("u", "v", frozenset({edge}))]
    placed_at = {"u": u, "v": v}
    for name, placed in (("u", u), ("v", v)):
        if placed.lying_on is not None:  # its bed, and the edge that lays it there
            nodes.append(Node(f"{name} bed", placed.lying_on.category))
            link = _lie_edge(spec, placed.category, placed.lying_on.category)
            edges.append(Edge(link.source.format(id=name), link.target.format(id=name), link.categories))
            placed_at[f"{name} bed"] = placed.lying_on
    compiled = compile_constraints(spec, [KeyframeDescription(tuple(nodes), tuple(edges))])
    state = compiled.zero_state()
    for name, placed in placed_at.items():
        state[0, 0, compiled.instances.index(name), [X, Y, Z, YAW, HEAD]] = _pose(spec, placed)
    out: dict[str, float] = {}
    for group in compiled.groups:
        for instance, value in zip(group.instances, group.costs(state, lam)[0], strict=True):
            if instance.implicit is None and instance.edge == edge:
                out[instance.template] = out.get(instance.template, 0.0) + float(value)
    return out


def placement_costs(spec: Spec | str | Path, u: Placed, *, before: Placed | None = None,
                    lam: float | None = None) -> dict[str, float]:
    """Cost of each placement template (``placement:``) that applies to ``u``, by template name; with
    ``before``, ``u``'s pose in the keyframe before, whose templates ``between keyframes`` read as ``v``."""
    spec = _spec(spec)
    frames = [KeyframeDescription((Node("u", u.category),), ())] * (1 if before is None else 2)
    compiled = compile_constraints(spec, frames)
    state = compiled.zero_state()
    for k, pose in enumerate([u] if before is None else [before, u]):
        state[0, k, 0, [X, Y, Z, YAW, HEAD]] = pose.x, pose.y, pose.z, pose.facing, pose.head
    out: dict[str, float] = {}
    for group in compiled.groups:
        for instance, value in zip(group.instances, group.costs(state, lam)[0], strict=True):
            if instance.frame == len(frames) - 1:
                out[instance.template] = out.get(instance.template, 0.0) + float(value)
    return out


def cost(spec: Spec | str | Path, edge: str, u: Placed, v: Placed, *, template: str | None = None,
         lam: float | None = None) -> float:
    """Weighted total cost of ``edge``'s applicable templates for ``u -> v`` (or of one template)."""
    spec_obj = _spec(spec)
    by_template = costs(spec_obj, edge, u, v, lam=lam)
    if template is not None:
        if template not in by_template:
            raise KeyError(f"template {template!r} of {edge!r} does not apply to {u.category} -> {v.category}; "
                           f"applicable: {sorted(by_template)}")
        return by_template[template]
    weights = {t.name: t.weight for t in spec_obj.edges[edge].templates}
    return float(np.sum([weights[name] * value for name, value in by_template.items()]))
