"""Transition orders between consecutive keyframe descriptions (section 5.4).

From G_k and G_{k+1}: the deleted nodes, the deleted edges (categories removed from node pairs that both
stay, so not removed by deleting a node), the added nodes and the added edges, one decision each. The
generator's four modules run in a fixed order — delete nodes, delete edges, add nodes, add edges (section
5.2) — and within each module the order is free: :func:`decision_sequence` shuffles each module's decisions
and concatenates them in module order, which is always a valid order (deleting a node first removes its
edges; adding a node first gives a new edge its ends).

Edges are decided per stored category ``(u, v, category)``; an interaction edge's reverse ``(v, u, f_ia(e))``
is implicit (it is never stored, see :class:`snippet.model.KeyframeDescription`), so it is no decision.
A node id present in both graphs is the same node; an id whose category changes is a deleted node and an
added one. Transitions are about structure: ``fixed`` flags are a sampling-time constraint and are not
decided (kept where a node or edge stays, off where one is added).

Examples
--------
>>> g0 = KeyframeDescription.build([("c", "chef"), ("o", "onion")], [("c", "o", "hold"), ("c", "c", "walking")])
>>> g1 = KeyframeDescription.build([("c", "chef"), ("p", "pot"), ("s", "soup")],
...                                [("c", "c", "standing"), ("s", "p", "inside")])
>>> t = transition(g0, g1)
>>> t.deleted_nodes, t.deleted_edges
(('o',), (('c', 'c', 'walking'),))
>>> t.added_nodes, t.added_edges
((('p', 'pot'), ('s', 'soup')), (('c', 'c', 'standing'), ('s', 'p', 'inside')))
>>> decisions = decision_sequence(g0, g1, rng=0)
>>> [type(d).__name__ for d in decisions]
['DeleteNode', 'DeleteEdge', 'AddNode', 'AddNode', 'AddEdge', 'AddEdge']
>>> apply(g0, decisions).structure() == g1.structure()
True
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from snippet.model import Edge, KeyframeDescription, Node


@dataclass(frozen=True)
class DeleteNode:
    """Module 1: delete node ``node`` and every edge at it."""

    node: str


@dataclass(frozen=True)
class DeleteEdge:
    """Module 2: delete category ``category`` from the edge ``source -> target``."""

    source: str
    target: str
    category: str


@dataclass(frozen=True)
class AddNode:
    """Module 3: add node ``node`` of category ``category``."""

    node: str
    category: str


@dataclass(frozen=True)
class AddEdge:
    """Module 4: add category ``category`` to the edge ``source -> target`` (a status when source is target)."""

    source: str
    target: str
    category: str


Decision = DeleteNode | DeleteEdge | AddNode | AddEdge


@dataclass(frozen=True)
class Transition:
    """The four sets of changes from G_k to G_{k+1}, each sorted (ids; then edges by source, target, category)."""

    deleted_nodes: tuple[str, ...]
    deleted_edges: tuple[tuple[str, str, str], ...]
    added_nodes: tuple[tuple[str, str], ...]
    added_edges: tuple[tuple[str, str, str], ...]

    @property
    def size(self) -> int:
        """The number of decisions (stops excluded)."""
        return len(self.deleted_nodes) + len(self.deleted_edges) + len(self.added_nodes) + len(self.added_edges)

    def decisions(self) -> list[list[Decision]]:
        """Each module's decisions in sorted order, modules in section 5.2's order."""
        return [[DeleteNode(n) for n in self.deleted_nodes],
                [DeleteEdge(*e) for e in self.deleted_edges],
                [AddNode(*n) for n in self.added_nodes],
                [AddEdge(*e) for e in self.added_edges]]


def _edge_set(g: KeyframeDescription) -> set[tuple[str, str, str]]:
    return {(e.source, e.target, c) for e in g.edges for c in e.categories}


def transition(g_k: KeyframeDescription, g_next: KeyframeDescription) -> Transition:
    """The deleted and added nodes and edges from ``g_k`` to ``g_next`` (section 5.4)."""
    before = {n.id: n.category for n in g_k.nodes}
    after = {n.id: n.category for n in g_next.nodes}
    kept = {i for i in before if after.get(i) == before[i]}
    deleted_nodes = sorted(set(before) - kept)
    added_nodes = sorted((i, after[i]) for i in set(after) - kept)
    old_edges, new_edges = _edge_set(g_k), _edge_set(g_next)
    # an edge at a deleted node goes with the node: not a decision of its own
    deleted_edges = sorted(e for e in old_edges - new_edges if e[0] in kept and e[1] in kept)
    added_edges = sorted(new_edges - {e for e in old_edges if e[0] in kept and e[1] in kept})
    return Transition(tuple(deleted_nodes), tuple(deleted_edges), tuple(added_nodes), tuple(added_edges))


def decision_sequence(g_k: KeyframeDescription, g_next: KeyframeDescription, rng=None) -> list[Decision]:
    """A random valid order of the decisions that turn ``g_k`` into ``g_next`` (section 5.4).

    ``rng``: a seed or a ``numpy.random.Generator``; the same seed gives the same order.
    """
    rng = np.random.default_rng(rng)
    out: list[Decision] = []
    for module in transition(g_k, g_next).decisions():
        out.extend(module[i] for i in rng.permutation(len(module)))
    return out


def apply(g: KeyframeDescription, decisions: Iterable[Decision]) -> KeyframeDescription:
    """Replay decisions on ``g``; each must be possible when it comes (``ValueError`` names the first that is not).

    Nodes keep ``g``'s order, added nodes follow in the order they were added.
    """
    nodes: dict[str, Node] = {n.id: n for n in g.nodes}
    edges: dict[tuple[str, str], set[str]] = {(e.source, e.target): set(e.categories) for e in g.edges}
    fixed = {(e.source, e.target) for e in g.edges if e.fixed}
    for step, decision in enumerate(decisions):
        match decision:
            case DeleteNode(node=node):
                if node not in nodes:
                    raise ValueError(f"decision {step}: no node {node!r} to delete")
                del nodes[node]
                edges = {pair: c for pair, c in edges.items() if node not in pair}
                fixed = {pair for pair in fixed if node not in pair}
            case DeleteEdge(source=source, target=target, category=category):
                if category not in edges.get((source, target), ()):
                    raise ValueError(f"decision {step}: no edge {source} -> {target} {category!r} to delete")
                edges[(source, target)].discard(category)
            case AddNode(node=node, category=category):
                if node in nodes:
                    raise ValueError(f"decision {step}: node {node!r} already exists")
                nodes[node] = Node(node, category)
            case AddEdge(source=source, target=target, category=category):
                for end in (source, target):
                    if end not in nodes:
                        raise ValueError(f"decision {step}: edge {source} -> {target} names a missing node {end!r}")
                if category in edges.get((source, target), ()):
                    raise ValueError(f"decision {step}: edge {source} -> {target} {category!r} already exists")
                edges.setdefault((source, target), set()).add(category)
            case _:
                raise TypeError(f"decision {step}: {decision!r} is not a decision")
    return KeyframeDescription(tuple(nodes.values()),
                               tuple(Edge(s, t, frozenset(c), (s, t) in fixed) for (s, t), c in edges.items() if c))


EMPTY = KeyframeDescription(())


def sequence_transitions(keyframes: Sequence[KeyframeDescription], from_empty: bool = False) -> list[Transition]:
    """The transition of every consecutive pair; ``from_empty`` starts at the empty G_0 (section 5.3's training)."""
    frames = [EMPTY, *keyframes] if from_empty else list(keyframes)
    return [transition(a, b) for a, b in zip(frames, frames[1:], strict=False)]
