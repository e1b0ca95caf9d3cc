"""Baselines for the keyframe description generator: a first-order Markov model over edit operations.

:class:`MarkovEditModel` is a proper probability model over the same decision stream as the torch generator
(section 5.2, :mod:`generator.protocol`), so the two NLLs per transition compare directly:

- the termination decision ``continue`` / ``end`` before each transition (section 5.3's f_termin; the
  first is always ``continue``, a sequence has at least one keyframe);
- then the four modules in order, each a run of decisions closed by its STOP: delete node, delete edge,
  add node, add edge (:mod:`generator.transitions`).

Each decision is abstracted to a *token* of categories: ``DeleteNode(category)``, ``DeleteEdge(source
category, target category, edge category)``, ``AddNode(category)``, ``AddEdge(source category, target
category, edge category)`` (a status on a self edge is a token of its own kind), one STOP per module, and the
two termination tokens. The model is

    p(decision) = p(token | previous token, label) * 1 / #(concrete candidates matching the token)

where p(token | previous, label) is the count of ``previous -> token`` in the training streams plus an
additive ``alpha``, restricted to the tokens *feasible* in the current graph (a node of that category to
delete, an edge to delete, a pair of nodes without that edge, and no edge deleted in this transition added
back) and renormalised over them; the concrete choice among the matching candidates (which onion, which
chef -> pot pair) is uniform. Added nodes need no choice: they are new. The token stream of a training
transition is one random valid order (:func:`generator.transitions.decision_sequence`), as in training the
generator (section 5.4).

Sampling follows the same model, restricted (by default) to the label's *support*: the tokens seen with the
label in training, as the generator samples only the categories and triples it saw (the smoothing mass of
unseen tokens would otherwise put the restaurant's statuses into the barber shop). Statuses go only on self
edges, interactions only between two distinct nodes, no edge twice, by construction of the tokens, so every
sampled sequence has a finite :meth:`MarkovEditModel.transition_nll` (whose likelihood is not restricted).

Examples
--------
>>> from generator.dataset import Sequence
>>> from snippet.model import KeyframeDescription, Snippet
>>> g1 = KeyframeDescription.build([("c", "chef"), ("o", "onion")], [("c", "o", "hold")])
>>> g2 = KeyframeDescription.build([("c", "chef"), ("o", "onion")], [("c", "c", "walking")])
>>> data = [Sequence(f"s{i}", "train", Snippet("cook", "kitchen", (g1, g2), source="x")) for i in range(3)]
>>> model = MarkovEditModel.fit(data, alpha=0.01)
>>> model.labels
('cook',)
>>> nll = model.transition_nll((g1, g2), "cook", rng=0)

The contexts are shared by both transitions, so the second one takes four coin flips, each learnt as one
half: continue (or end) after the add-edge STOP, a deleted edge (or none) after the delete-node STOP, no added
node (or one) after the delete-edge STOP, and the final end. Adding ``walking`` rather than ``hold`` is
nearly certain: ``hold``, deleted in this very transition, is not a candidate to add back.

>>> round(nll[1] / math.log(2), 2)
4.03
>>> frames = model.sample("cook", rng=1)
>>> all(math.isfinite(x) for x in model.transition_nll(frames, "cook", rng=0))
True
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Sequence

import numpy as np

from generator.transitions import AddEdge, AddNode, DeleteEdge, DeleteNode, decision_sequence
from snippet.model import Edge, KeyframeDescription, Node

TERM, DN, DE, AN, AE = "termination", "delete node", "delete edge", "add node", "add edge"
PHASES = (DN, DE, AN, AE)  # section 5.2's module order
CONTINUE, END = 0, 1  # the termination phase's two tokens
BOS = ("begin", 0)  # the context of the first termination decision


class MarkovEditModel:
    """p(token | previous token, label) with additive smoothing over feasible tokens (see the module).

    Build it with :meth:`fit`. ``labels`` are the activity labels of the training sequences.
    """

    def __init__(self, labels, node_categories, interactions, statuses, counts, alpha: float, max_nodes: int):
        self.labels = tuple(labels)
        self.node_categories = tuple(node_categories)
        self.interactions = tuple(interactions)
        self.statuses = tuple(statuses)
        self.alpha = float(alpha)
        self.max_nodes = int(max_nodes)
        self._counts = counts  # {(label, previous token): Counter({token: count})}
        self._tables: dict = {}  # the same as (indices, counts) arrays, built when first needed
        self._support: dict = {}  # (label, phase) -> tokens seen with the label, a boolean mask
        self.node_index = {c: i for i, c in enumerate(self.node_categories)}
        self.interaction_index = {c: i for i, c in enumerate(self.interactions)}
        self.status_index = {c: i for i, c in enumerate(self.statuses)}
        C, E, S = len(self.node_categories), len(self.interactions), len(self.statuses)
        self._n_interaction_tokens = C * C * E
        self.sizes = {TERM: 2, DN: C + 1, AN: C + 1, DE: C * C * E + C * S + 1, AE: C * C * E + C * S + 1}

    def __repr__(self) -> str:
        return (f"MarkovEditModel(labels={self.labels!r}, alpha={self.alpha}, {len(self.node_categories)} node and "
                f"{len(self.interactions) + len(self.statuses)} edge categories)")

    # -- fitting -------------------------------------------------------------------------------------------

    @classmethod
    def fit(cls, sequences: Iterable, alpha: float = 0.01, seed: int = 0, vocabulary: Iterable | None = None,
            ) -> MarkovEditModel:
        """Count token bigrams per label over ``sequences`` (:class:`generator.dataset.Sequence`, all used).

        ``alpha``: the additive smoothing (> 0, so every feasible token keeps a finite NLL). ``seed``: the
        random decision orders of the training streams. ``vocabulary``: further sequences whose categories the
        model should know (with zero counts), as the generator's vocabulary knows every split's categories;
        by default the training sequences' own.
        """
        if not alpha > 0:
            raise ValueError(f"alpha must be positive, got {alpha}")
        sequences = list(sequences)
        if not sequences:
            raise ValueError("no training sequences")
        nodes, interactions, statuses = set(), set(), set()
        largest = 0
        for sequence in [*sequences, *(vocabulary or ())]:
            for frame in sequence.snippet.keyframes:
                largest = max(largest, len(frame.nodes))
                nodes.update(n.category for n in frame.nodes)
                for edge in frame.edges:
                    (statuses if edge.is_self else interactions).update(edge.categories)
        labels = sorted({s.snippet.label for s in sequences})
        # a generous cap on the graph's size keeps sampling finite; the same cap holds when scoring
        model = cls(labels, sorted(nodes), sorted(interactions), sorted(statuses), {}, alpha, 2 * largest + 10)
        rng = np.random.default_rng(seed)
        for sequence in sequences:
            label = sequence.snippet.label
            previous = BOS
            for tokens in model._token_streams(sequence.snippet.keyframes, rng):
                for token in tokens:
                    model._counts.setdefault((label, previous), Counter())[token] += 1
                    previous = token
        return model

    def _token_streams(self, keyframes, rng):
        """The token stream of each transition from the empty graph (termination, modules, STOPs, final end)."""
        previous_frame = KeyframeDescription(())
        for k, frame in enumerate(keyframes):
            tokens = [(TERM, CONTINUE)]
            phase_tokens = {p: [] for p in PHASES}
            for decision in decision_sequence(previous_frame, frame, rng):
                phase, index, _ = self.token_of(decision, previous_frame, frame)
                phase_tokens[phase].append((phase, index))
            for phase in PHASES:
                tokens += phase_tokens[phase] + [(phase, self.sizes[phase] - 1)]
            if k == len(keyframes) - 1:
                tokens.append((TERM, END))
            yield tokens
            previous_frame = frame

    # -- tokens --------------------------------------------------------------------------------------------

    def _edge_token(self, source_category: str, target_category: str, category: str, is_self: bool) -> int:
        """The index of an edge token in the delete/add edge phases (KeyError for an unknown category)."""
        if is_self:
            return (self._n_interaction_tokens + self.node_index[source_category] * len(self.statuses)
                    + self.status_index[category])
        C, E = len(self.node_categories), len(self.interactions)
        return (self.node_index[source_category] * C + self.node_index[target_category]) * E + \
            self.interaction_index[category]

    def token_of(self, decision, before: KeyframeDescription, after: KeyframeDescription):
        """(phase, token index, readable token) of one decision; categories come from the graph it acts on."""
        match decision:
            case DeleteNode(node=node):
                category = before.node(node).category
                return DN, self.node_index[category], (DN, category)
            case DeleteEdge(source=s, target=t, category=c):
                cs, ct = before.node(s).category, before.node(t).category
                return DE, self._edge_token(cs, ct, c, s == t), (DE, cs, ct, c)
            case AddNode(category=category):
                return AN, self.node_index[category], (AN, category)
            case AddEdge(source=s, target=t, category=c):
                cs, ct = after.node(s).category, after.node(t).category
                return AE, self._edge_token(cs, ct, c, s == t), (AE, cs, ct, c)
        raise TypeError(f"{decision!r} is not a decision")

    def knows(self, frame: KeyframeDescription) -> bool:
        """Whether every category of ``frame`` is in the model's vocabulary, each edge category of its kind."""
        if any(n.category not in self.node_index for n in frame.nodes):
            return False
        for edge in frame.edges:
            known = self.status_index if edge.is_self else self.interaction_index
            if any(c not in known for c in edge.categories):
                return False
        return True

    def _table(self, label: str, previous):
        """(token indices, counts) seen after ``previous`` with ``label``, as arrays (empty when never seen)."""
        key = (label, previous)
        table = self._tables.get(key)
        if table is None:
            counts = self._counts.get(key, {})
            indices = np.fromiter((t[1] for t in counts), dtype=np.int64, count=len(counts))
            values = np.fromiter(counts.values(), dtype=float, count=len(counts))
            table = self._tables[key] = (indices, values)
        return table

    def log_probability(self, label: str, previous, index: int, feasible: np.ndarray) -> float:
        """log p(token | previous, label) over the feasible tokens (``feasible``: this phase's boolean mask)."""
        if not feasible[index]:
            return -math.inf
        indices, counts = self._table(label, previous)
        seen = counts[feasible[indices]].sum() if len(indices) else 0.0
        mine = counts[indices == index].sum() if len(indices) else 0.0
        return math.log(mine + self.alpha) - math.log(seen + self.alpha * np.count_nonzero(feasible))

    def support(self, label: str, phase: str) -> np.ndarray:
        """The tokens of ``phase`` seen with ``label`` in training (a boolean mask; STOPs always included)."""
        key = (label, phase)
        mask = self._support.get(key)
        if mask is None:
            mask = np.zeros(self.sizes[phase], dtype=bool)
            mask[-1] = True  # the STOP (for the termination phase: end)
            for (seen_label, _), counts in self._counts.items():
                if seen_label == label:
                    mask[[index for p, index in counts if p == phase]] = True
            self._support[key] = mask
        return mask

    def _draw(self, label: str, previous, feasible: np.ndarray, rng: np.random.Generator,
              temperature: float) -> int:
        weights = feasible * self.alpha
        indices, counts = self._table(label, previous)
        if len(indices):
            np.add.at(weights, indices, counts * feasible[indices])
        if temperature != 1.0:
            weights = np.where(feasible, weights, 0.0) ** (1.0 / temperature)
        cumulative = np.cumsum(weights)
        return int(min(np.searchsorted(cumulative, rng.random() * cumulative[-1], side="right"), len(weights) - 1))

    # -- the protocol --------------------------------------------------------------------------------------

    def _check_label(self, label: str):
        if label not in self.labels:
            raise ValueError(f"unknown activity label {label!r}; the model knows: {', '.join(self.labels)}")

    def transition_nll(self, keyframes: Sequence[KeyframeDescription], label: str, rng) -> list[float]:
        """NLL in nats of each transition from the empty graph (see :class:`generator.protocol.SequenceModel`).

        A transition to or from a graph with a category the model does not know has NLL ``inf``.
        """
        self._check_label(label)
        rng = np.random.default_rng(rng)
        out = []
        previous_token = BOS
        before = KeyframeDescription(())
        for k, after in enumerate(keyframes):
            decisions = decision_sequence(before, after, rng)  # drawn even when not scored: same orders after
            if not (self.knows(before) and self.knows(after)):
                out.append(math.inf)
                before, previous_token = after, (AE, self.sizes[AE] - 1)
                continue
            state = EditState(self, before)
            nll = -self.log_probability(label, previous_token, CONTINUE, state.feasible(TERM, k))
            previous_token = (TERM, CONTINUE)
            phase_of = {DeleteNode: DN, DeleteEdge: DE, AddNode: AN, AddEdge: AE}
            queue = list(decisions)
            for phase in PHASES:
                while queue and phase_of[type(queue[0])] == phase:
                    decision = queue.pop(0)
                    _, index, _ = self.token_of(decision, before, after)
                    nll -= self.log_probability(label, previous_token, index, state.feasible(phase))
                    nll += math.log(state.candidates(phase, index))  # the uniform concrete choice
                    state.apply(decision, index)
                    previous_token = (phase, index)
                stop = self.sizes[phase] - 1
                nll -= self.log_probability(label, previous_token, stop, state.feasible(phase))
                previous_token = (phase, stop)
            if k == len(keyframes) - 1:
                nll -= self.log_probability(label, previous_token, END, state.feasible(TERM, k + 1))
            out.append(float(nll))
            before = after
        return out

    def sample(self, label: str, rng, temperature: float = 1.0, max_keyframes: int = 20,
               init: KeyframeDescription | None = None, support: bool = True) -> list[KeyframeDescription]:
        """A sequence G_1..G_T drawn from the model (T <= ``max_keyframes``; the cap is outside the model).

        ``init``: G_0 instead of the empty graph; its ``fixed`` nodes and edges are never deleted, and a node
        with a fixed edge is not deleted either (it would take the edge with it). ``support``: draw only
        tokens seen with the label in training (see the module); False draws from the smoothed model itself.
        """
        self._check_label(label)
        if not temperature > 0:
            raise ValueError(f"temperature must be positive, got {temperature}")
        rng = np.random.default_rng(rng)
        graph = init if init is not None else KeyframeDescription(())
        if not self.knows(graph):
            raise ValueError("the initial graph has categories the model does not know")
        state = EditState(self, graph)
        frames: list[KeyframeDescription] = []
        previous = BOS
        def feasible(phase: str, frames_so_far: int = 0) -> np.ndarray:
            mask = state.feasible(phase, frames_so_far)
            return mask & self.support(label, phase) if support else mask  # a STOP is always left

        while len(frames) < max_keyframes:
            token = self._draw(label, previous, feasible(TERM, len(frames)), rng, temperature)
            previous = (TERM, token)
            if token == END:
                break
            state.start_transition()
            for phase in PHASES:
                stop = self.sizes[phase] - 1
                while True:
                    index = self._draw(label, previous, feasible(phase), rng, temperature)
                    previous = (phase, index)
                    if index == stop:
                        break
                    state.apply(state.choose(phase, index, rng), index)
            frames.append(state.graph())
        return frames


class EditState:
    """A graph being edited, with per-token counts of what each token could act on (for feasibility)."""

    def __init__(self, model: MarkovEditModel, graph: KeyframeDescription):
        self.model = model
        C, S = len(model.node_categories), len(model.statuses)
        self.C, self.S = C, S
        self.nodes: dict[str, int] = {}  # id -> category index
        self.fixed_nodes: set[str] = set()  # never deleted: fixed, or at a fixed edge
        self.fixed_flags = {node.id for node in graph.nodes if node.fixed}
        self.edges: dict[tuple[str, str], set[str]] = {}
        self.fixed_pairs: set[tuple[str, str]] = set()
        self.n = np.zeros(C, dtype=np.int64)  # nodes per category
        self.deletable = np.zeros(C, dtype=np.int64)  # of them, the ones that may be deleted
        size = model.sizes[AE] - 1
        self.edge_count = np.zeros(size, dtype=np.int64)  # existing deletable edges per edge token
        self.blocked = np.zeros(size, dtype=np.int64)  # existing or deleted-this-transition, per edge token
        self.deleted: set[tuple[str, str, str]] = set()
        self.next_id = 0
        for node in graph.nodes:
            self.nodes[node.id] = model.node_index[node.category]
            self.n[self.nodes[node.id]] += 1
            if node.fixed:
                self.fixed_nodes.add(node.id)
        for edge in graph.edges:
            self.edges[(edge.source, edge.target)] = set(edge.categories)
            if edge.fixed:
                self.fixed_pairs.add((edge.source, edge.target))
                self.fixed_nodes.update((edge.source, edge.target))
            for category in edge.categories:
                index = self._edge_index(edge.source, edge.target, category)
                self.blocked[index] += 1
                if not edge.fixed:
                    self.edge_count[index] += 1
        for node_id, c in self.nodes.items():
            if node_id not in self.fixed_nodes:
                self.deletable[c] += 1

    def _edge_index(self, source: str, target: str, category: str) -> int:
        m = self.model
        cats = m.node_categories
        return m._edge_token(cats[self.nodes[source]], cats[self.nodes[target]], category, source == target)

    def start_transition(self):
        for s, t, c in self.deleted:  # what was deleted in the last transition may come back now
            if s in self.nodes and t in self.nodes:
                self.blocked[self._edge_index(s, t, c)] -= 1
        self.deleted = set()

    def feasible(self, phase: str, frames_so_far: int = 0) -> np.ndarray:
        m = self.model
        if phase == TERM:
            return np.array([True, frames_so_far > 0])  # a sequence has at least one keyframe
        if phase == DN:
            return np.append(self.deletable > 0, True)
        if phase == AN:
            return np.append(np.full(self.C, len(self.nodes) < m.max_nodes), True)
        if phase == DE:
            return np.append(self.edge_count > 0, True)
        return np.append(self._free() > 0, True)

    def _free(self) -> np.ndarray:
        """Per add-edge token, the number of node pairs that could take it."""
        n = self.n
        pairs = np.outer(n, n) - np.diag(n)  # ordered pairs of distinct nodes per category pair
        interactions = np.repeat(pairs.reshape(-1), len(self.model.interactions))
        statuses = np.repeat(n, self.S)
        return np.concatenate([interactions, statuses]) - self.blocked

    def candidates(self, phase: str, index: int) -> int:
        if phase == DN:
            return int(self.deletable[index])
        if phase == DE:
            return int(self.edge_count[index])
        if phase == AN:
            return 1
        return int(self._free()[index])

    # -- applying and choosing ------------------------------------------------------------------------------

    def _edge_candidates(self, index: int) -> list[tuple[str, str, str]]:
        """Every concrete (source, target, category) an edge token could add, in a stable order."""
        m = self.model
        C, E, S = self.C, len(m.interactions), self.S
        if index >= C * C * E:
            c, s = divmod(index - C * C * E, S)
            category = m.statuses[s]
            return [(v, v, category) for v, cv in self.nodes.items() if cv == c
                    and category not in self.edges.get((v, v), ()) and (v, v, category) not in self.deleted]
        pair, i = divmod(index, E)
        cu, cv = divmod(pair, C)
        category = m.interactions[i]
        return [(u, v, category) for u, a in self.nodes.items() if a == cu for v, b in self.nodes.items()
                if b == cv and u != v and category not in self.edges.get((u, v), ())
                and (u, v, category) not in self.deleted]

    def choose(self, phase: str, index: int, rng: np.random.Generator):
        """A concrete decision for a token, uniform among the candidates."""
        m = self.model
        if phase == DN:
            options = [v for v, c in self.nodes.items() if c == index and v not in self.fixed_nodes]
            return DeleteNode(options[rng.integers(len(options))])
        if phase == DE:
            options = [(s, t, c) for (s, t), cats in self.edges.items() if (s, t) not in self.fixed_pairs
                       for c in sorted(cats) if self._edge_index(s, t, c) == index]
            return DeleteEdge(*options[rng.integers(len(options))])
        if phase == AN:
            category = m.node_categories[index]
            while True:
                self.next_id += 1
                node_id = f"{category.replace(' ', '_')}{self.next_id}"
                if node_id not in self.nodes:
                    return AddNode(node_id, category)
        options = self._edge_candidates(index)
        return AddEdge(*options[rng.integers(len(options))])

    def apply(self, decision, index: int):
        """Apply a decision whose token index is ``index`` (the caller checked it is feasible)."""
        match decision:
            case DeleteNode(node=node):
                for (s, t), cats in list(self.edges.items()):
                    if node in (s, t):
                        for c in cats:
                            i = self._edge_index(s, t, c)
                            self.blocked[i] -= 1
                            self.edge_count[i] -= 1
                        del self.edges[(s, t)]
                for s, t, c in [d for d in self.deleted if node in d[:2]]:
                    self.blocked[self._edge_index(s, t, c)] -= 1
                    self.deleted.discard((s, t, c))
                self.n[index] -= 1
                self.deletable[index] -= 1
                del self.nodes[node]
            case DeleteEdge(source=s, target=t, category=c):
                self.edges[(s, t)].discard(c)
                if not self.edges[(s, t)]:
                    del self.edges[(s, t)]
                self.edge_count[index] -= 1
                self.deleted.add((s, t, c))  # stays blocked: an edge deleted in a transition is not added back
            case AddNode(node=node):
                self.nodes[node] = index
                self.n[index] += 1
                self.deletable[index] += 1
            case AddEdge(source=s, target=t, category=c):
                self.edges.setdefault((s, t), set()).add(c)
                self.blocked[index] += 1
                self.edge_count[index] += 1

    def graph(self) -> KeyframeDescription:
        cats = self.model.node_categories
        nodes = tuple(Node(v, cats[c], v in self.fixed_flags) for v, c in self.nodes.items())
        edges = tuple(Edge(s, t, frozenset(c), (s, t) in self.fixed_pairs) for (s, t), c in self.edges.items() if c)
        return KeyframeDescription(nodes, edges)
