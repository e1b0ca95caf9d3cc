"""Keyframes as graphs for the generator, without torch: disjoint unions of graphs (:class:`GraphUnion`), stored
edges, the venue's support and the add-edges module's candidates. Teacher forcing (:mod:`generator.encoding`) and
the sampler (:mod:`generator.sampling`) share them."""

from __future__ import annotations

import numpy as np

from generator.rules import SpecRules
from generator.vocabulary import GeneratorVocabulary
from snippet.model import KeyframeDescription


class GraphUnion:
    """A disjoint union of graphs being built: node categories, message edges with multi-hot categories."""

    def __init__(self, vocabulary: GeneratorVocabulary):
        self.vocabulary = vocabulary
        self.categories: list[int] = []
        self.graph: list[int] = []
        self.source: list[int] = []
        self.target: list[int] = []
        self.features: list[tuple[int, int]] = []  # (message edge row, category column)
        self.n_graphs = 0

    def add(self, nodes: dict[str, str], edges: dict[tuple[str, str], set[str]]) -> dict[str, int]:
        """Add one graph; returns ``{node id: row}``. Unknown categories raise ``KeyError``."""
        g = self.n_graphs
        self.n_graphs += 1
        rows = {}
        for node, category in nodes.items():
            rows[node] = len(self.categories)
            self.categories.append(self.vocabulary.node_index[category])
            self.graph.append(g)
        n_edges = self.vocabulary.n_edge_categories
        messages: dict[tuple[int, int], set[int]] = {}
        for (s, t), categories in edges.items():
            forward = messages.setdefault((rows[s], rows[t]), set())
            reverse = messages.setdefault((rows[t], rows[s]), set()) if s != t else None
            for c in categories:
                index = self.vocabulary.edge_index[c]
                forward.add(index)
                if reverse is not None:  # f_ia(e): the reverse direction's own embedding
                    reverse.add(n_edges + index)
        for (s, t), columns in sorted(messages.items()):
            row = len(self.source)
            self.source.append(s)
            self.target.append(t)
            self.features.extend((row, c) for c in sorted(columns))
        return rows

    def arrays(self) -> dict:
        """The union as numpy arrays (the sampler's, :mod:`generator.inference`): ``categories``, ``graph``,
        ``source``, ``target`` (int64) and ``features``, the multi-hot ``(M, 2|E|)`` float32 message edge categories."""
        features = np.zeros((len(self.source), 2 * self.vocabulary.n_edge_categories), dtype=np.float32)
        if self.features:
            rows, columns = zip(*self.features, strict=True)
            features[list(rows), list(columns)] = 1.0
        return {"categories": np.array(self.categories, dtype=np.int64), "graph": np.array(self.graph, dtype=np.int64),
                "source": np.array(self.source, dtype=np.int64), "target": np.array(self.target, dtype=np.int64),
                "features": features, "n_graphs": self.n_graphs}

    def tensors(self) -> dict:
        """:meth:`arrays` as torch tensors (teacher forcing, :mod:`generator.encoding`)."""
        import torch  # training's: the sampler never calls this

        return {name: torch.from_numpy(value) if isinstance(value, np.ndarray) else value
                for name, value in self.arrays().items()}


def graph_state(g: KeyframeDescription) -> tuple[dict[str, str], dict[tuple[str, str], set[str]]]:
    """A keyframe as mutable plain data: ``{id: category}`` in node order and ``{(s, t): {categories}}``."""
    return {n.id: n.category for n in g.nodes}, {(e.source, e.target): set(e.categories) for e in g.edges}


def stored_edges(edges: dict[tuple[str, str], set[str]]) -> list[tuple[str, str, str]]:
    """Every stored (source, target, category), sorted: the delete-edges module's candidates in order."""
    return sorted((s, t, c) for (s, t), categories in edges.items() for c in categories)


def support_by_pair(vocabulary: GeneratorVocabulary, venue: str) -> dict[tuple[str, str], tuple[str, ...]]:
    """The venue's supported edge categories per (source category, target category)."""
    out: dict[tuple[str, str], list[str]] = {}
    for u, v, c in vocabulary.triples_of(venue):
        out.setdefault((u, v), []).append(c)
    return {pair: tuple(sorted(c)) for pair, c in out.items()}


def add_edge_candidates(vocabulary: GeneratorVocabulary, support: dict, nodes: dict[str, str],
                        excluded: set[tuple[str, str, str]], rules: SpecRules | None = None,
                        ) -> tuple[list[tuple[str, str, str]], int]:
    """The add-edges module's supported candidates (in node order, then category) and how many others there are.

    A candidate is a (source, target, category) with a status category on a self pair or an interaction on
    two nodes, not in ``excluded`` (existing or deleted in this transition; all of those are valid triples).
    With ``rules`` the others (OTHER's pool) are only those the venue's spec allows.
    """
    statuses, interactions = set(vocabulary.statuses), set(vocabulary.interactions)
    by_category: dict[str, list[str]] = {}
    for node, category in nodes.items():
        by_category.setdefault(category, []).append(node)
    position = {node: i for i, node in enumerate(nodes)}
    candidates = []
    for (cu, cv), categories in support.items():
        for u in by_category.get(cu, ()):
            for v in by_category.get(cv, ()):
                kinds = statuses if u == v else interactions
                candidates.extend((u, v, c) for c in categories if c in kinds and (u, v, c) not in excluded)
    candidates.sort(key=lambda t: (position[t[0]], position[t[1]], t[2]))
    if rules is not None:
        def allowed(t):
            return (nodes[t[0]], nodes[t[1]], t[2]) in rules.allowed
        n_valid = rules.allowed_count(nodes, statuses, interactions) - sum(map(allowed, excluded))
        return candidates, n_valid - sum(map(allowed, candidates))
    n = len(nodes)
    n_valid = n * (n - 1) * len(interactions) + n * len(statuses) - len(excluded)
    return candidates, n_valid - len(candidates)
