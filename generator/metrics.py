"""Metrics over keyframe description sequences: distance to the training data, novelty, uniqueness, validity
against a venue spec, causality of added items, and label recognisability (issue 5, section 7.2).

Plain functions over sequences of :class:`snippet.model.KeyframeDescription` (a *sequence* is any sequence of
keyframes, G_1..G_T). Node ids are arbitrary: every comparison between two sequences is up to a renaming
of ids; within one sequence an id is one instance across its keyframes.

Examples
--------
>>> from snippet.model import KeyframeDescription as G
>>> a = G.build([("c", "chef"), ("o", "onion")], [("c", "o", "hold")])
>>> b = G.build([("x", "chef"), ("y", "onion")], [("x", "y", "hold"), ("x", "x", "walking")])
>>> distances = EditDistance()
>>> distances.keyframes(a, b)
1.0
>>> distances.sequences([a, a], [a, b])  # 1 edit over the 3 + 3 + 3 + 4 nodes and edges of both sequences
0.07692307692307693
>>> novelty([[b]], training=[[a], [b]]), StructureIndex([[a], [a], [b], [b]]).classes
(0.0, 2)
"""

from __future__ import annotations

import math
import warnings
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import networkx as nx
import numpy as np
from scipy.optimize import linear_sum_assignment, minimize

from dsl.descriptions import attachments, edge_facts, violations
from generator.transitions import sequence_transitions
from snippet.model import KeyframeDescription

Frames = Sequence[KeyframeDescription]
_BIG = 1e6  # an impossible assignment (a node deleted in the place of another)


# -- graph edit distance ---------------------------------------------------------------------------------


class _Prepared:
    """What the edit distance needs of one keyframe, computed once: category codes, the adjacency matrix of
    edge-category-set codes (0: no edge), degrees and local signatures."""

    __slots__ = ("n", "categories", "adjacency", "degree", "signatures", "n_edges", "size", "category_counts")
    # signatures: (n, number of signatures known when prepared) counts; later signatures are zero columns

    def __init__(self, g: KeyframeDescription, codes: dict, signature_index: dict):
        ids = [n.id for n in g.nodes]
        position = {node_id: i for i, node_id in enumerate(ids)}
        self.n = len(ids)
        self.categories = np.array([codes.setdefault(("node", n.category), len(codes) + 1) for n in g.nodes],
                                   dtype=np.int64)
        self.adjacency = np.zeros((self.n, self.n), dtype=np.int64)
        keys: list[list[int]] = [[] for _ in ids]
        for e in g.edges:
            s, t = position[e.source], position[e.target]
            code = codes.setdefault(("edge", e.categories), len(codes) + 1)
            self.adjacency[s, t] = code
            # a node's local structure: its incident edges as (direction, categories, other end's category)
            if s == t:
                keys[s].append(signature_index.setdefault(("self", code), len(signature_index)))
            else:
                keys[s].append(signature_index.setdefault(("out", code, self.categories[t]), len(signature_index)))
                keys[t].append(signature_index.setdefault(("in", code, self.categories[s]), len(signature_index)))
        self.signatures = np.zeros((self.n, len(signature_index)))
        for i, node_keys in enumerate(keys):
            for key in node_keys:
                self.signatures[i, key] += 1
        nonzero = self.adjacency != 0
        self.degree = nonzero.sum(axis=0) + nonzero.sum(axis=1) - np.diagonal(nonzero)  # a self edge once
        self.n_edges = int(nonzero.sum())
        self.size = self.n + self.n_edges
        self.category_counts = Counter(self.categories.tolist())


class EditDistance:
    """Graph edit distances with a cache of prepared keyframes (one instance per comparison job).

    The distance is an upper bound of the exact graph edit distance with unit costs (exact GED is
    exponential): the cost of the edit path given by a node mapping, where the mapping comes from bipartite
    assignments (Riesen & Bunke's approximation, ``scipy.optimize.linear_sum_assignment``). The first
    assignment's cost of matching two nodes is 1 if their categories differ plus half the difference of their
    incident edges (direction, categories, neighbour's category); each further round (up to
    :attr:`rounds`) re-solves it with the edges at a node that the current mapping of the other nodes would
    keep, which resolves symmetric cases (two chefs each holding an onion) that local structure cannot. The
    cheapest mapping found wins. Under it, every node substitution with another category, node deletion and
    insertion costs 1, and every edge (ordered pair with its set of categories) deleted, inserted, or kept with
    another set of categories costs 1.
    """

    rounds = 3

    def __init__(self):
        self._codes: dict = {}
        self._signature_index: dict = {}
        self._prepared: dict[int, tuple[KeyframeDescription, _Prepared]] = {}

    def prepare(self, g: KeyframeDescription) -> _Prepared:
        entry = self._prepared.get(id(g))
        if entry is None or entry[0] is not g:  # the entry keeps g alive, so its id is not reused
            entry = self._prepared[id(g)] = (g, _Prepared(g, self._codes, self._signature_index))
        return entry[1]

    def keyframes(self, a: KeyframeDescription, b: KeyframeDescription) -> float:
        """The approximate graph edit distance between two keyframe descriptions: at most |V| + |E| of both
        (delete everything, insert everything).

        >>> from snippet.model import KeyframeDescription as G
        >>> a = G.build([("w", "waiter"), ("t", "table")], [("w", "t", "on the side of")])
        >>> b = G.build([("w", "waiter"), ("t", "table"), ("p", "plate")], [("w", "t", "look at"), ("p", "t", "above")])
        >>> EditDistance().keyframes(a, a), EditDistance().keyframes(a, b)  # a plate and its edge, one relabel
        (0.0, 3.0)
        """
        return self._distance(self.prepare(a), self.prepare(b))

    @staticmethod
    def _assign(pa: _Prepared, pb: _Prepared, substitution: np.ndarray) -> np.ndarray:
        """The node mapping (a's node -> b's node, -1: deleted) of the cheapest assignment."""
        n, m = pa.n, pb.n
        cost = np.full((n + m, n + m), _BIG)
        cost[:n, :m] = substitution
        cost[n:, m:] = 0.0
        cost[np.arange(n), m + np.arange(n)] = 1 + pa.degree / 2  # delete node i and its edges
        cost[n + np.arange(m), np.arange(m)] = 1 + pb.degree / 2  # insert node j and its edges
        rows, cols = linear_sum_assignment(cost)
        mapping = np.full(n, -1, dtype=np.int64)
        keep = (rows < n) & (cols < m)
        mapping[rows[keep]] = cols[keep]
        return mapping

    @staticmethod
    def _path_cost(pa: _Prepared, pb: _Prepared, mapping: np.ndarray) -> int:
        """The unit cost of the edit path of ``mapping``: node relabels, deletions, insertions; edge deletions,
        insertions, relabels."""
        mapped = mapping >= 0
        matched = int(mapped.sum())
        cost = int((pa.categories[mapped] != pb.categories[mapping[mapped]]).sum()) + (pa.n - matched) + \
            (pb.n - matched)
        s, t = np.nonzero(pa.adjacency)
        fs, ft = mapping[s], mapping[t]
        both = (fs >= 0) & (ft >= 0)
        image = np.zeros(len(s), dtype=np.int64)
        image[both] = pb.adjacency[fs[both], ft[both]]
        kept = image != 0
        cost += int((~kept).sum())  # deleted
        cost += int((image[kept] != pa.adjacency[s[kept], t[kept]]).sum())  # relabelled
        cost += pb.n_edges - int(kept.sum())  # inserted
        return cost

    def _distance(self, pa: _Prepared, pb: _Prepared) -> float:
        n, m = pa.n, pb.n
        if n == 0 or m == 0:
            return float(pa.size + pb.size)
        relabel = (pa.categories[:, None] != pb.categories[None, :]).astype(float)
        sa, sb = pa.signatures, pb.signatures
        width = max(sa.shape[1], sb.shape[1])
        sa = np.pad(sa, ((0, 0), (0, width - sa.shape[1]))) if sa.shape[1] < width else sa
        sb = np.pad(sb, ((0, 0), (0, width - sb.shape[1]))) if sb.shape[1] < width else sb
        local = np.abs(sa[:, None, :] - sb[None, :, :]).sum(axis=2) / 2
        mapping = self._assign(pa, pb, relabel + local)
        best = self._path_cost(pa, pb, mapping)
        bound = self.lower_bound(pa, pb)
        a, b = pa.adjacency, pb.adjacency
        off = ~np.eye(n, dtype=bool)
        padded = np.zeros((m + 1, m + 1), dtype=np.int64)  # row and column m: a deleted node's image
        padded[:m, :m] = b
        self_kept = (np.diagonal(a)[:, None] == np.diagonal(b)[None, :]) & (np.diagonal(a)[:, None] != 0)
        for _ in range(self.rounds):
            if best <= bound:
                break  # no mapping does better
            image = np.where(mapping >= 0, mapping, m)
            # edges i -> k kept if i maps to j: b[j, f(k)] == a[i, k]; likewise k -> i; and i's self edge
            out_kept = ((padded[:m, image][None, :, :] == a[:, None, :]) & (a[:, None, :] != 0) & off[:, None, :])
            in_kept = ((padded[image, :m].T[None, :, :] == a.T[:, None, :]) & (a.T[:, None, :] != 0)
                       & off[:, None, :])
            kept = out_kept.sum(axis=2) + in_kept.sum(axis=2) + self_kept
            refined = self._assign(pa, pb, relabel + (pa.degree[:, None] + pb.degree[None, :] - 2 * kept) / 2)
            if np.array_equal(refined, mapping):
                break
            mapping = refined
            best = min(best, self._path_cost(pa, pb, mapping))
        return float(best)

    def lower_bound(self, pa: _Prepared, pb: _Prepared) -> float:
        """A lower bound of :meth:`keyframes` under any node mapping: unmatched or relabelled nodes, edge counts."""
        same = sum(min(count, pb.category_counts.get(c, 0)) for c, count in pa.category_counts.items())
        return max(pa.n, pb.n) - same + abs(pa.n_edges - pb.n_edges)

    def sequences(self, a: Frames, b: Frames) -> float:
        """Normalised edit distance of two sequences of the same length, in [0, 1].

        The sum over keyframes of :meth:`keyframes` (G_k of ``a`` against G_k of ``b``) divided by the sum over
        keyframes of |V| + |E| of both, i.e. Σ_k GED(a_k, b_k) / Σ_k (|V_ak| + |E_ak| + |V_bk| + |E_bk|): 0 for
        identical sequences, never above 1 since deleting all of ``a`` and inserting all of ``b`` is an edit
        path of exactly that cost. A node turned into one of another category costs 1, half of deleting and
        inserting it. Two empty sequences are at distance 0.

        >>> from snippet.model import KeyframeDescription as G
        >>> a = G.build([("w", "waiter")], [("w", "w", "walking")])
        >>> b = G.build([("t", "table")])
        >>> d = EditDistance()
        >>> d.sequences([a], [a]), d.sequences([a], [b]), d.sequences([a], [G(())])
        (0.0, 0.6666666666666666, 1.0)
        """
        if len(a) != len(b):
            raise ValueError(f"sequences of different lengths ({len(a)} and {len(b)}): compare equal lengths")
        pa, pb = [self.prepare(g) for g in a], [self.prepare(g) for g in b]
        total = sum(x.size + y.size for x, y in zip(pa, pb, strict=True))
        if total == 0:
            return 0.0
        return sum(self._distance(x, y) for x, y in zip(pa, pb, strict=True)) / total

    def closest(self, generated: Frames, training: Sequence[Frames]) -> tuple[float, int]:
        """The :meth:`sequences` distance from ``generated`` to the closest sequence of ``training``.

        Compared with the training sequences of the same length; when none has that length, with those of the
        closest length (both, when two lengths are equally close), over the shorter length (the longer one is
        truncated to its first keyframes). Returns ``(distance, compared length)``; ``(nan, 0)`` when
        ``training`` is empty. Candidates are visited in order of a lower bound and dropped once the bound
        reaches the best distance found, so the result equals the minimum over all candidates.

        >>> from snippet.model import KeyframeDescription as G
        >>> a, b = G.build([("w", "waiter")]), G.build([("t", "table")])
        >>> EditDistance().closest([a, b], [[a, a], [a, b], [b]])
        (0.0, 2)
        >>> EditDistance().closest([a, a, a], [[b], [a, b]])  # no length 3: the first two keyframes
        (0.25, 2)
        """
        if not training or not generated:
            return math.nan, 0
        lengths = {len(t) for t in training}
        gap = min(abs(length - len(generated)) for length in lengths)
        candidates = [t for t in training if abs(len(t) - len(generated)) == gap]
        best, best_length = math.inf, 0
        scored = []
        for t in candidates:
            length = min(len(t), len(generated))
            pa, pb = [self.prepare(g) for g in generated[:length]], [self.prepare(g) for g in t[:length]]
            total = sum(x.size + y.size for x, y in zip(pa, pb, strict=True))
            bounds = [self.lower_bound(x, y) for x, y in zip(pa, pb, strict=True)]
            scored.append((sum(bounds) / total if total else 0.0, length, pa, pb, bounds, total))
        scored.sort(key=lambda item: item[0])
        for bound, length, pa, pb, bounds, total in scored:
            if bound >= best:
                break  # sorted by bound: no later candidate can be closer
            if not total:
                best, best_length = 0.0, length
                continue
            running = sum(bounds)  # the bound with the keyframes computed so far replaced by their distance
            for x, y, low in zip(pa, pb, bounds, strict=True):
                running += self._distance(x, y) - low
                if running / total >= best:
                    break  # this candidate cannot be closer any more
            else:
                best, best_length = running / total, length
        return best, best_length


@dataclass(frozen=True)
class DistanceReport:
    """:func:`mean_closest_distance`'s result: the mean and, per generated sequence, its distance."""

    mean: float
    distances: tuple[float, ...]
    other_length: int  # generated sequences compared with a training sequence of another length


def mean_closest_distance(generated: Sequence[Frames], training: Sequence[Frames],
                          distances: EditDistance | None = None) -> DistanceReport:
    """The mean over ``generated`` of the distance to the closest of ``training`` (:meth:`EditDistance.closest`).

    Callers compare sequences of one activity label with the training sequences of that label. ``distances``:
    an :class:`EditDistance` to share its cache of prepared keyframes between calls.

    >>> from snippet.model import KeyframeDescription as G
    >>> a, b = G.build([("w", "waiter")]), G.build([("t", "table")])
    >>> mean_closest_distance([[a], [b], [a, b, b]], [[a], [a, b]])
    DistanceReport(mean=0.16666666666666666, distances=(0.0, 0.5, 0.0), other_length=1)
    """
    cache = distances or EditDistance()
    results = [cache.closest(g, training) for g in generated]
    distances = tuple(d for d, _ in results)
    finite = [d for d in distances if not math.isnan(d)]
    other = sum(length != len(g) for g, (_, length) in zip(generated, results, strict=True) if length)
    return DistanceReport(float(np.mean(finite)) if finite else math.nan, distances, other)


# -- novelty and uniqueness ------------------------------------------------------------------------------


def _temporal_graph(frames: Frames) -> nx.DiGraph:
    """One graph for a whole sequence: a node per instance labelled with its category and the keyframes it
    is in, an edge per ordered pair labelled with its categories in every keyframe."""
    graph = nx.DiGraph()
    presence: dict[str, list[str]] = {}
    category: dict[str, str] = {}
    pairs: dict[tuple[str, str], list[str]] = {}
    for k, frame in enumerate(frames):
        for node in frame.nodes:
            category.setdefault(node.id, node.category)
            presence.setdefault(node.id, []).append(str(k))
        for edge in frame.edges:
            pairs.setdefault((edge.source, edge.target), []).append(f"{k}:{'|'.join(sorted(edge.categories))}")
    for node_id, where in presence.items():
        graph.add_node(node_id, label=f"{category[node_id]}@{','.join(where)}")
    for (s, t), labels in pairs.items():
        graph.add_edge(s, t, label=";".join(labels))
    return graph


class StructureIndex:
    """Sequences grouped by structure up to a renaming of ids: a Weisfeiler-Lehman hash of the sequence's
    temporal graph, confirmed by an exact isomorphism test among sequences of one hash. Two sequences have one
    structure when they are identical up to a renaming of node ids (categories, edges, and which instance is
    which across keyframes); ``classes`` counts the structures added (uniqueness: classes / sequences).

    >>> from snippet.model import KeyframeDescription as G
    >>> [G.build([("a", "chef"), ("b", "pot")], [("a", "b", "look at")])] in StructureIndex(
    ...     [[G.build([("p", "pot"), ("q", "chef")], [("q", "p", "look at")])]])
    True
    >>> [G.build([("a", "chef")]), G.build([("a", "chef")])] in StructureIndex(
    ...     [[G.build([("a", "chef")]), G.build([("b", "chef")])]])  # another chef: not the same
    False
    """

    def __init__(self, sequences: Iterable[Frames] = ()):
        self._groups: dict[tuple, list[nx.DiGraph]] = {}
        self.classes = 0
        for frames in sequences:
            self.add(frames)

    @staticmethod
    def _key(frames: Frames, graph: nx.DiGraph) -> tuple:
        with warnings.catch_warnings():  # networkx 3.5 says its directed hashes changed: they are compared only
            warnings.simplefilter("ignore", UserWarning)  # with hashes of the same run
            wl = nx.weisfeiler_lehman_graph_hash(graph, node_attr="label", edge_attr="label", iterations=3)
        return len(frames), graph.number_of_nodes(), graph.number_of_edges(), wl

    def _find(self, frames: Frames) -> tuple[tuple, nx.DiGraph, bool]:
        graph = _temporal_graph(frames)
        key = self._key(frames, graph)
        same = any(nx.is_isomorphic(graph, other, node_match=_same_label, edge_match=_same_label)
                   for other in self._groups.get(key, ()))
        return key, graph, same

    def __contains__(self, frames: Frames) -> bool:
        return self._find(frames)[2]

    def add(self, frames: Frames) -> bool:
        """Add a sequence; True when no sequence of the same structure was there."""
        key, graph, same = self._find(frames)
        if not same:
            self._groups.setdefault(key, []).append(graph)
            self.classes += 1
        return not same


def _same_label(a: dict, b: dict) -> bool:
    return a["label"] == b["label"]


def novelty(generated: Sequence[Frames], training: Iterable[Frames] | StructureIndex) -> float:
    """The fraction of ``generated`` sequences identical in structure (up to a renaming of ids, see
    :class:`StructureIndex`) to none of ``training``; nan for no generated sequences.

    >>> from snippet.model import KeyframeDescription as G
    >>> a, b = G.build([("w", "waiter")]), G.build([("t", "table")])
    >>> novelty([[a], [b], [a, b]], [[a]])
    0.6666666666666666
    """
    if not generated:
        return math.nan
    index = training if isinstance(training, StructureIndex) else StructureIndex(training)
    return sum(g not in index for g in generated) / len(generated)


# -- validity against a venue spec -----------------------------------------------------------------------


def keyframe_problems(spec, frames: Frames, k: int) -> list[str]:
    """Why keyframe k of a sequence does not fit the venue spec (empty when it fits).

    Checked: node categories known to the spec; each node keeps its category through the sequence; edge
    categories known, statuses only on self edges and interactions only between two nodes; each edge
    category allowed between its nodes' categories (the edge's ``when``, and a status's ``when`` for its
    node); attachments consistent (one parent per child, no cycle); no item held by two characters; the spec's
    description rules (:mod:`dsl.descriptions`: a sitter has a seat, two hands at most, ...). The reasons name
    categories, not ids, so that they add up over many sequences.

    Examples
    --------
    >>> from dsl.spec import load_spec
    >>> from snippet.model import KeyframeDescription as G
    >>> kitchen = load_spec("specs/kitchen.yaml")
    >>> g = G.build([("a", "chef"), ("b", "chef"), ("o", "onion"), ("k", "counter")],
    ...             [("a", "o", "hold"), ("b", "o", "hold"), ("k", "o", "hold"), ("o", "o", "ready")])
    >>> for reason in keyframe_problems(kitchen, [g], 0):
    ...     print(reason)
    'hold' not allowed from 'counter' to 'onion'
    'onion' held by two characters
    """
    frame = frames[k]
    problems: list[str] = []
    earlier: dict[str, str] = {}
    for previous in frames[:k]:
        for node in previous.nodes:
            earlier.setdefault(node.id, node.category)
    for node in frame.nodes:
        if node.category not in spec.categories:
            problems.append(f"unknown node category {node.category!r}")
        elif earlier.get(node.id, node.category) != node.category:
            problems.append(f"a node changes category from {earlier[node.id]!r} to {node.category!r}")
    for edge in frame.edges:
        cu = spec.categories.get(frame.node(edge.source).category)
        cv = spec.categories.get(frame.node(edge.target).category)
        for category in sorted(edge.categories):
            definition = spec.edges.get(category)
            if definition is None:
                problems.append(f"unknown edge category {category!r}")
            elif definition.is_self and not edge.is_self:
                problems.append(f"status {category!r} on an edge between two nodes")
            elif edge.is_self and not definition.is_self:
                problems.append(f"interaction {category!r} on a self edge")
            elif cu is None or cv is None:
                continue  # the unknown node category is the problem
            elif spec.condition(definition.when, cu, cv, edge_facts(frames, k, edge.source, edge.target)) is False:
                if definition.is_self:
                    problems.append(f"status {category!r} not for {cu.name!r}")
                else:
                    problems.append(f"{category!r} not allowed from {cu.name!r} to {cv.name!r}")
    parents: dict[str, set[str]] = {}
    holders: dict[str, set[str]] = {}
    links = attachments(spec, frames, k)
    for child, parent in ((link.child, link.parent) for link in links):
        parents.setdefault(child, set()).add(parent)
        if spec.categories[frame.node(parent).category].is_character:
            holders.setdefault(child, set()).add(parent)
    for child in sorted(parents):
        category = frame.node(child).category
        if len(holders.get(child, ())) > 1:
            problems.append(f"{category!r} held by two characters")
        elif len(parents[child]) > 1:
            problems.append(f"{category!r} attached to two parents")
    single = {child: next(iter(p)) for child, p in parents.items() if len(p) == 1}
    for start in sorted(single):
        seen, node = {start}, single[start]
        while node in single:
            if node == start:
                problems.append(f"attachment cycle through {frame.node(start).category!r}")
                break
            if node in seen:
                break  # a cycle not through start: reported from its own members
            seen.add(node)
            node = single[node]
    for broken in violations(spec, frame, links, k):
        if broken.rule.role == "child" and len(parents.get(broken.node, ())) > 1:
            continue  # reported above as two holders or two parents
        problems.append(f"{broken.category!r} breaks the rule {broken.rule.name!r}")
    return problems


@dataclass(frozen=True)
class ValidityReport:
    """:func:`validity`'s result: counts of valid keyframes and sequences, and the reasons of the others."""

    keyframes: int
    valid_keyframes: int
    sequences: int
    valid_sequences: int
    reasons: Counter = field(default_factory=Counter)  # reason -> number of keyframes it occurs in

    @property
    def keyframe_rate(self) -> float:
        return self.valid_keyframes / self.keyframes if self.keyframes else math.nan

    @property
    def sequence_rate(self) -> float:
        return self.valid_sequences / self.sequences if self.sequences else math.nan


def validity(spec, sequences: Iterable[Frames]) -> ValidityReport:
    """Check every keyframe of every sequence with :func:`keyframe_problems`; a sequence is valid when all its
    keyframes are.

    >>> from dsl.spec import load_spec
    >>> from snippet.model import KeyframeDescription as G
    >>> kitchen = load_spec("specs/kitchen.yaml")
    >>> good = G.build([("c", "chef"), ("o", "onion")], [("c", "o", "hold")])
    >>> bad = G.build([("c", "chef"), ("o", "onion")], [("o", "c", "hold")])
    >>> report = validity(kitchen, [[good, good], [good, bad]])
    >>> report.keyframe_rate, report.sequence_rate, dict(report.reasons)
    (0.75, 0.5, {"'hold' not allowed from 'onion' to 'chef'": 1})
    """
    n_frames = n_valid_frames = n_sequences = n_valid_sequences = 0
    reasons: Counter = Counter()
    for frames in sequences:
        n_sequences += 1
        all_valid = True
        for k in range(len(frames)):
            problems = keyframe_problems(spec, frames, k)
            n_frames += 1
            if problems:
                all_valid = False
                reasons.update(set(problems))
            else:
                n_valid_frames += 1
        n_valid_sequences += all_valid
    return ValidityReport(n_frames, n_valid_frames, n_sequences, n_valid_sequences, reasons)


# -- causality -------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CausalityReport:
    """:func:`causality`'s result: added movable items, those with no cause, and their categories."""

    added: int
    uncaused: int
    categories: Counter = field(default_factory=Counter)  # category -> uncaused count

    @property
    def rate(self) -> float:
        """The fraction of added items with no cause (nan when no item was added)."""
        return self.uncaused / self.added if self.added else math.nan


def item_causes(spec, frames: Frames, k: int, item: str) -> list[str]:
    """How item ``item`` of keyframe k came to be there: ``"carried"`` when a chain of attachments
    (:func:`attachments`) leads from it to a character (held, or in a dish that is held, ...), ``"source"``
    when it, or what it is attached to, has an edge (either direction) to a node whose category
    ``produces`` the item's category in the spec (a dispenser, a pot). Empty when neither.

    >>> from dsl.spec import load_spec
    >>> from snippet.model import KeyframeDescription as G
    >>> kitchen = load_spec("specs/kitchen.yaml")
    >>> g = G.build([("c", "chef"), ("o", "onion"), ("p", "pot"), ("s", "soup"), ("k", "counter"), ("d", "dish")],
    ...             [("c", "o", "hold"), ("s", "p", "inside"), ("d", "k", "above")])
    >>> item_causes(kitchen, [g], 0, "o"), item_causes(kitchen, [g], 0, "s"), item_causes(kitchen, [g], 0, "d")
    (['carried'], ['source'], [])
    """
    frame = frames[k]
    category = frame.node(item).category
    parents: dict[str, list[str]] = {}
    for child, parent in ((link.child, link.parent) for link in attachments(spec, frames, k)):
        parents.setdefault(child, []).append(parent)
    chain, todo = [], [item]
    while todo:  # the item and everything it hangs from
        node = todo.pop()
        if node in chain:
            continue
        chain.append(node)
        todo.extend(parents.get(node, ()))
    causes = []
    if any(spec.categories.get(frame.node(n).category) is not None
           and spec.categories[frame.node(n).category].is_character for n in chain[1:]):
        causes.append("carried")
    linked = set(chain)
    neighbours = {e.target if e.source in linked else e.source for e in frame.edges
                  if (e.source in linked) != (e.target in linked)}
    neighbours |= linked - {item}
    if any(category in getattr(spec.categories.get(frame.node(n).category), "produces", ()) for n in neighbours):
        causes.append("source")
    return causes


def causality(spec, sequences: Iterable[Frames]) -> CausalityReport:
    """Count the movable items added in a sequence that appear neither carried by a character nor at a
    source that produces them (:func:`item_causes`): the paper's named failure (section 8).

    An item is *added* in G_{k+1} when its id is not in G_k, for k >= 1: the items of a sequence's first
    keyframe are its initial scene and need no cause. Movable items are the spec's ``item`` categories;
    nodes of categories the spec does not know are left to :func:`validity`.

    >>> from dsl.spec import load_spec
    >>> from snippet.model import KeyframeDescription as G
    >>> kitchen = load_spec("specs/kitchen.yaml")
    >>> g1 = G.build([("c", "chef"), ("d", "onion dispenser")])
    >>> g2 = G.build([("c", "chef"), ("d", "onion dispenser"), ("o", "onion"), ("x", "dish")],
    ...              [("c", "o", "hold")])
    >>> report = causality(kitchen, [[g1, g2]])
    >>> report.added, report.uncaused, report.rate, dict(report.categories)
    (2, 1, 0.5, {'dish': 1})
    """
    added = uncaused = 0
    categories: Counter = Counter()
    for frames in sequences:
        for k in range(1, len(frames)):
            before = frames[k - 1]
            for node in frames[k].nodes:
                definition = spec.categories.get(node.category)
                if node.id in before or definition is None or "movable" not in definition.labels:
                    continue
                added += 1
                if not item_causes(spec, frames, k, node.id):
                    uncaused += 1
                    categories[node.category] += 1
    return CausalityReport(added, uncaused, categories)


# -- label recognisability ----------------------------------------------------------------------------------


def sequence_features(frames: Frames) -> Counter:
    """Bag-of-categories and bag-of-edits features of one sequence (names -> values).

    Per keyframe on average: nodes of each category (``node:C``), edges of each category (``edge:E``); per
    transition on average: nodes deleted and added of each category (``-node:C``, ``+node:C``), edge
    categories deleted and added (``-edge:E``, ``+edge:E``); and ``length``, the log of the keyframe count.

    >>> from snippet.model import KeyframeDescription as G
    >>> f = sequence_features([G.build([("c", "chef")]), G.build([("c", "chef")], [("c", "c", "walking")])])
    >>> f["node:chef"], f["+edge:walking"], round(f["length"], 3)
    (1.0, 1.0, 0.693)
    """
    features: Counter = Counter()
    K = max(len(frames), 1)
    for frame in frames:
        for node in frame.nodes:
            features[f"node:{node.category}"] += 1 / K
        for edge in frame.edges:
            for category in edge.categories:
                features[f"edge:{category}"] += 1 / K
    transitions = sequence_transitions(frames)
    T = max(len(transitions), 1)
    for k, t in enumerate(transitions):
        before = frames[k]
        for node in t.deleted_nodes:
            features[f"-node:{before.node(node).category}"] += 1 / T
        for _, category in t.added_nodes:
            features[f"+node:{category}"] += 1 / T
        for _, _, category in t.deleted_edges:
            features[f"-edge:{category}"] += 1 / T
        for _, _, category in t.added_edges:
            features[f"+edge:{category}"] += 1 / T
    features["length"] = math.log(len(frames)) if frames else 0.0
    return features


class LabelClassifier:
    """Multinomial logistic regression on :func:`sequence_features` (log1p, standardised), L2-regularised,
    fitted by L-BFGS on the whole training set (deterministic).

    >>> from snippet.model import KeyframeDescription as G
    >>> cook = [[G.build([("c", "chef"), ("p", "pot")], [("c", "p", "look at")])]] * 3
    >>> serve = [[G.build([("w", "waiter"), ("t", "table")], [("w", "t", "on the side of")])]] * 3
    >>> classifier = LabelClassifier.fit(cook + serve, ["cook"] * 3 + ["serve"] * 3)
    >>> classifier.predict([cook[0], serve[0]])
    ['cook', 'serve']
    """

    def __init__(self, labels, names, mean, scale, weights):
        self.labels = tuple(labels)
        self.names = tuple(names)
        self._index = {name: i for i, name in enumerate(self.names)}
        self.mean, self.scale, self.weights = mean, scale, weights

    def _matrix(self, sequences: Iterable[Frames]) -> np.ndarray:
        rows = []
        for frames in sequences:
            row = np.zeros(len(self.names))
            for name, value in sequence_features(frames).items():
                i = self._index.get(name)
                if i is not None:  # a feature never seen in training carries no weight
                    row[i] = value
            rows.append(row)
        x = np.log1p(np.array(rows).reshape(-1, len(self.names)))
        return np.hstack([(x - self.mean) / self.scale, np.ones((len(x), 1))])

    @classmethod
    def fit(cls, sequences: Sequence[Frames], labels: Sequence[str], l2: float = 1e-2) -> LabelClassifier:
        if len(sequences) != len(labels) or not sequences:
            raise ValueError("one label per sequence, and at least one sequence")
        classes = sorted(set(labels))
        names = sorted({name for frames in sequences for name in sequence_features(frames)})
        model = cls(classes, names, np.zeros(len(names)), np.ones(len(names)), None)
        x = model._matrix(sequences)[:, :-1]
        mean, scale = x.mean(axis=0), x.std(axis=0)
        scale[scale == 0] = 1.0
        model.mean, model.scale = mean, scale
        x = model._matrix(sequences)
        y = np.array([classes.index(label) for label in labels])
        n, d, c = len(x), x.shape[1], len(classes)
        onehot = np.eye(c)[y]

        def loss(flat):
            w = flat.reshape(d, c)
            logits = x @ w
            logits -= logits.max(axis=1, keepdims=True)
            log_p = logits - np.log(np.exp(logits).sum(axis=1, keepdims=True))
            value = -(onehot * log_p).sum() / n + l2 * (w[:-1] ** 2).sum() / 2
            gradient = x.T @ (np.exp(log_p) - onehot) / n
            gradient[:-1] += l2 * w[:-1]
            return value, gradient.reshape(-1)

        result = minimize(loss, np.zeros(d * c), jac=True, method="L-BFGS-B", options={"maxiter": 500})
        model.weights = result.x.reshape(d, c)
        return model

    def predict(self, sequences: Sequence[Frames]) -> list[str]:
        if not sequences:
            return []
        scores = self._matrix(sequences) @ self.weights
        return [self.labels[i] for i in np.argmax(scores, axis=1)]
