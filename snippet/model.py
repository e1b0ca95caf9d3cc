"""The shared data model: keyframe descriptions (section 4.1), poses (section 4.2), activity snippets.

Plain, immutable data. A :class:`KeyframeDescription` is a set of nodes and a set of edges; several
categories between one ordered pair live on one :class:`Edge` with a set of categories; statuses are
self edges ``(v, v)``. Reverse interaction categories (the f_ia bijection) are not stored here: the
generator derives them for message passing (:mod:`generator.encoding`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

CHARACTER = "character"
OBJECT = "object"
# statuses that say only a posture, in the order a character's animation label prefers them; any other status
# (eating, cooking, ...) says what a character does
POSTURES = ("walking", "sitting", "standing")


@dataclass(frozen=True)
class Node:
    """An instance in a keyframe: an id, a category and whether generators must leave it alone."""

    id: str
    category: str
    fixed: bool = False


@dataclass(frozen=True)
class Edge:
    """All edges from ``source`` to ``target`` of one keyframe, merged (section 4.1)."""

    source: str
    target: str
    categories: frozenset[str]
    fixed: bool = False

    def __post_init__(self):
        object.__setattr__(self, "categories", frozenset(self.categories))
        if not self.categories:
            raise ValueError(f"edge {self.source} -> {self.target} has no category")

    @property
    def is_self(self) -> bool:
        return self.source == self.target


@dataclass(frozen=True)
class KeyframeDescription:
    """One keyframe description G_k = <V_k, E_k>.

    Examples
    --------
    >>> g = KeyframeDescription.build(
    ...     nodes=[("w", "waiter"), ("t", "table")],
    ...     edges=[("w", "t", "on the side of"), ("w", "w", "walking"), ("w", "t", "look at")])
    >>> sorted(g.edge("w", "t").categories)
    ['look at', 'on the side of']
    >>> g.statuses("w")
    frozenset({'walking'})
    """

    nodes: tuple[Node, ...]
    edges: tuple[Edge, ...] = ()
    _node_index: dict = field(default=None, init=False, repr=False, compare=False, hash=False)
    _edge_index: dict = field(default=None, init=False, repr=False, compare=False, hash=False)

    def __post_init__(self):
        nodes = tuple(self.nodes)
        ids = [n.id for n in nodes]
        if len(set(ids)) != len(ids):
            duplicate = next(i for i in ids if ids.count(i) > 1)
            raise ValueError(f"node id {duplicate!r} appears twice")
        merged: dict[tuple[str, str], Edge] = {}
        for edge in self.edges:
            for end in (edge.source, edge.target):
                if end not in ids:
                    raise ValueError(f"edge {edge.source} -> {edge.target} names a missing node {end!r}")
            key = (edge.source, edge.target)
            if key in merged:
                old = merged[key]
                edge = Edge(edge.source, edge.target, old.categories | edge.categories,
                            old.fixed or edge.fixed)
            merged[key] = edge
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "edges", tuple(sorted(merged.values(), key=lambda e: (e.source, e.target))))
        object.__setattr__(self, "_node_index", {n.id: n for n in nodes})
        object.__setattr__(self, "_edge_index", {(e.source, e.target): e for e in self.edges})

    @classmethod
    def build(cls, nodes: Iterable, edges: Iterable = ()) -> KeyframeDescription:
        """Build from tuples: nodes ``(id, category[, fixed])``, edges ``(source, target, category)``."""
        node_objs = [n if isinstance(n, Node) else Node(*n) for n in nodes]
        edge_objs = []
        for e in edges:
            if isinstance(e, Edge):
                edge_objs.append(e)
            else:
                source, target, categories, *rest = e
                categories = {categories} if isinstance(categories, str) else set(categories)
                edge_objs.append(Edge(source, target, frozenset(categories), *rest))
        return cls(tuple(node_objs), tuple(edge_objs))

    def node(self, node_id: str) -> Node:
        return self._node_index[node_id]

    def __contains__(self, node_id: str) -> bool:
        return node_id in self._node_index

    def edge(self, source: str, target: str) -> Edge | None:
        return self._edge_index.get((source, target))

    def has(self, source: str, target: str, category: str) -> bool:
        edge = self._edge_index.get((source, target))
        return edge is not None and category in edge.categories

    def has_from(self, source: str, category: str) -> bool:
        """Whether an edge of ``category`` goes from ``source`` to another node."""
        return any(e.source == source and e.target != source and category in e.categories for e in self.edges)

    def has_to(self, target: str, category: str, besides: str) -> bool:
        """Whether an edge of ``category`` goes to ``target`` from a node other than ``besides`` and ``target``
        (somebody else holds the form)."""
        return any(e.target == target and e.source not in (target, besides) and category in e.categories
                   for e in self.edges)

    def statuses(self, node_id: str) -> frozenset[str]:
        edge = self._edge_index.get((node_id, node_id))
        return edge.categories if edge else frozenset()

    def interactions(self) -> Iterable[tuple[str, str, str]]:
        """Every directed interaction ``(u, v, category)``, self edges excluded, in a stable order."""
        for edge in self.edges:
            if not edge.is_self:
                for category in sorted(edge.categories):
                    yield edge.source, edge.target, category

    def structure(self) -> tuple:
        """A hashable summary that ignores ids' spelling order: used to drop repeated keyframes."""
        return (tuple(sorted((n.id, n.category) for n in self.nodes)),
                tuple(sorted((e.source, e.target, tuple(sorted(e.categories))) for e in self.edges)))

    # -- networkx ---------------------------------------------------------------------------------

    def to_networkx(self):
        """A ``networkx.DiGraph``: node attributes ``category``, ``fixed``; edge ``categories``, ``fixed``.

        For users' own graph analyses; networkx is loaded only when this is called.

        Examples
        --------
        >>> g = KeyframeDescription.build([("a", "customer"), ("c", "chair")], [("a", "c", "sit on")])
        >>> graph = g.to_networkx()
        >>> graph.nodes["a"]["category"], sorted(graph.edges["a", "c"]["categories"])
        ('customer', ['sit on'])
        >>> KeyframeDescription.from_networkx(graph) == g
        True
        """
        import networkx as nx  # only for this conversion: the ground's other users never load it

        graph = nx.DiGraph()
        for node in self.nodes:
            graph.add_node(node.id, category=node.category, fixed=node.fixed)
        for edge in self.edges:
            graph.add_edge(edge.source, edge.target, categories=set(edge.categories), fixed=edge.fixed)
        return graph

    @classmethod
    def from_networkx(cls, graph) -> KeyframeDescription:
        """The keyframe description of a ``networkx.DiGraph`` as :meth:`to_networkx` writes it (an edge's
        ``categories`` may also be one ``category`` string)."""
        nodes = [Node(str(n), data["category"], bool(data.get("fixed", False)))
                 for n, data in graph.nodes(data=True)]
        edges = []
        for s, t, data in graph.edges(data=True):
            categories = data.get("categories", data.get("category"))
            categories = {categories} if isinstance(categories, str) else set(categories)
            edges.append(Edge(str(s), str(t), frozenset(categories), bool(data.get("fixed", False))))
        return cls(tuple(nodes), tuple(edges))


@dataclass(frozen=True)
class CharacterPose:
    """(p_c, θ_cb, θ_ch): position, body yaw, head yaw relative to the body (section 4.2)."""

    position: tuple[float, float, float]
    body: float
    head: float = 0.0

    @property
    def yaw(self) -> float:
        """The yaw that turns the character's footprint: its body's."""
        return self.body


@dataclass(frozen=True)
class ObjectPose:
    """(p_o, θ_o): position and yaw."""

    position: tuple[float, float, float]
    orientation: float

    @property
    def yaw(self) -> float:
        return self.orientation


Pose = CharacterPose | ObjectPose


def local_point(pose: Pose, x: float, y: float) -> tuple[float, float]:
    """The world point ``(x, y)`` in the frame of ``pose``: origin at its position, +x along its yaw.

    >>> [round(v, 6) for v in local_point(ObjectPose((1.0, 0.0, 0.0), math.pi / 2), 1.0, 2.0)]
    [2.0, 0.0]
    """
    px, py, _ = pose.position
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    dx, dy = x - px, y - py
    return c * dx + s * dy, -s * dx + c * dy


def world_point(pose: Pose, x: float, y: float) -> tuple[float, float]:
    """The point ``(x, y)`` of the frame of ``pose`` in the world: the inverse of :func:`local_point`.

    >>> [round(v, 6) for v in world_point(ObjectPose((1.0, 0.0, 0.0), math.pi / 2), 2.0, 0.0)]
    [1.0, 2.0]
    """
    px, py, _ = pose.position
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return px + c * x - s * y, py + s * x + c * y


def wrap_angle(theta: float) -> float:
    """An angle in (-π, π].

    >>> round(wrap_angle(3 * math.pi / 2), 6) == round(-math.pi / 2, 6)
    True
    """
    wrapped = math.remainder(theta, 2 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def shortest_turn(a, b):
    """The signed turn from yaw ``a`` to yaw ``b`` the short way, in [-π, π); floats or numpy arrays alike.

    >>> round(shortest_turn(3.0, -3.0), 6), shortest_turn(0.0, math.pi)
    (0.283185, -3.141592653589793)
    """
    return (b - a + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class Snippet:
    """An activity snippet Γ = {(G_k, Φ_k)}: a label, a venue, keyframe descriptions, optional poses."""

    label: str
    venue: str
    keyframes: tuple[KeyframeDescription, ...]
    poses: tuple[Mapping[str, Pose], ...] | None = None
    source: str | None = None  # where the sequence came from: "synthetic", "overcooked-human", ...

    def __post_init__(self):
        object.__setattr__(self, "keyframes", tuple(self.keyframes))
        if self.poses is not None:
            object.__setattr__(self, "poses", tuple(self.poses))
            if len(self.poses) != len(self.keyframes):
                raise ValueError(f"{len(self.poses)} pose sets for {len(self.keyframes)} keyframes")

    @property
    def instance_ids(self) -> list[str]:
        """Every node id in order of first appearance."""
        seen: dict[str, None] = {}
        for frame in self.keyframes:
            for node in frame.nodes:
                seen.setdefault(node.id)
        return list(seen)

    @property
    def fixed_ids(self) -> frozenset[str]:
        """Ids of nodes ``fixed`` in some keyframe: in a snippet made from a real scene, the real instances."""
        return frozenset(node.id for frame in self.keyframes for node in frame.nodes if node.fixed)
