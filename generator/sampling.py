"""Sampling keyframe description sequences from a trained generator (sections 5.2, 5.3, 7.3, 7.4).

Each transition runs the four modules in order, each until it picks STOP, with the model's probabilities
divided in log space by ``temperature``. What a user fixed is never touched: ``fixed`` nodes (and the ends of
``fixed`` edges) get probability zero of being deleted, ``fixed`` edges of losing a category, in every
transition.

A partial graph (``init``) is the start of the first transition: its nodes and edges are taken as that
transition's first decisions, already made (add nodes, then add edges, as in a training order), and the
model continues from there (section 7.3, step 2) — it adds what the activity needs and stops. For an
interactive step (section 7.3), :meth:`Sampler.sample` with ``history`` and ``forced`` does the same from the
last keyframe of a sequence with the player's changes as the transition's forced first decisions.

Sampling is restricted to the training support (see :mod:`generator.vocabulary`): node categories seen with
the label; no add-edges OTHER choice (edge triples never seen in the venue); no edge that gives a node a
combination of signatures its category never carries (in a hand and on a counter, held twice); no edge that
points one of a pair of interactions elsewhere than the other when training always has them on one target (a
chef on the side of one fixture and in contact with another); and no STOP
in *add edges* while a node added after the first keyframe has not arrived one of the ways its category
arrives in training (held by a character, inside the pot that makes it) when a candidate would give it one;
a transition whose new nodes still did not arrive so is drawn again (rejection, :data:`RETRIES` times), and
failing that, such nodes are left out of it.
What a user or a player controls is locked (:class:`Locks`, sections 7.3 and 7.4): a locked node (a real
person or object, the player's character, what the player just acted on) is never deleted and the model
neither adds nor removes its outgoing edges and statuses — only what others do to it (a virtual waiter
may talk to a real customer); and no edge of an ``attaching`` category (``hold``: the target rides on the
source) is added to a locked target, which must stay where it was measured or put.
The venue spec's rules a model was trained under (:mod:`generator.rules`) are part of its distribution and
apply in every transition, restricted or not: they are masks of the model, the same in training.
``restrict=False`` samples the model's whole distribution (whose log-probability then equals the
teacher-forced likelihood of the same decisions, which the tests use).

The arithmetic is numpy's (:class:`generator.inference.InferenceModel`, the model's forward pass in float32): a
checkpoint loads and samples without torch. A torch :class:`generator.model.GraphGenerator` given to
:class:`Sampler` is sampled through its weights as they are at that moment.

Budgets are counts, never time: at most ``max_keyframes`` keyframes, at most :data:`MAX_NODES` nodes, and per
module at most :data:`MAX_STEPS` decisions — in the two edge modules, :data:`STEPS_PER_NODE` per node of the graph
where that is more (:func:`edge_budget`: a keyframe of 64 nodes may need more than 64 new edges, and a budget cut
short of them left sitters without their seats while STOP was still barred) — so sampling always ends.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from generator.errors import GenerationError
from generator.graphs import GraphUnion, add_edge_candidates, stored_edges, support_by_pair
from generator.inference import InferenceModel, sigmoid
from generator.rules import DeleteState, RuleState, entry_barred, foreign_barred
from generator.transitions import AddEdge, AddNode, Decision, DeleteEdge, DeleteNode
from snippet.model import Edge, KeyframeDescription, Node

MAX_STEPS = 64  # decisions per module per transition (the edge modules: see edge_budget)
MAX_NODES = 64  # nodes per keyframe
# the edge modules' decisions per node where more than MAX_STEPS: the training data (both datasets) holds at most
# 2.6 edges per node in a keyframe and adds at most 1.9 per node in a transition
STEPS_PER_NODE = 4
RETRIES = 10  # draws of a transition until its new nodes all arrived a learned way (restricted sampling)


def edge_budget(nodes: int) -> int:
    """The most decisions of an edge module (delete edges, add edges) on a graph of ``nodes`` nodes: the budget
    grows with the graph, so it cuts only a module gone astray, never one short of what a large keyframe needs.

    >>> edge_budget(10), edge_budget(16), edge_budget(64)
    (64, 64, 256)
    """
    return max(MAX_STEPS, STEPS_PER_NODE * nodes)


@dataclass
class SampleResult:
    """A sampled sequence, its log-probability (nats, of the decisions taken, not renormalised for the
    restrictions) and its decisions."""

    keyframes: list[KeyframeDescription]
    log_probability: float
    decisions: list[list[Decision]]  # per transition, in the order taken (forced ones included)
    stopped: str  # "terminated" (f_termin chose to stop) or "max keyframes"


@dataclass(frozen=True)
class Locks:
    """What the model may not touch in a transition (see the module docstring)."""

    nodes: frozenset[str] = frozenset()
    attaching: frozenset[str] = frozenset()  # edge categories whose target becomes attached to the source
    kept: frozenset[str] = frozenset()  # nodes that are only kept: never deleted, their edges free

    def allows(self, u: str, v: str, category: str) -> bool:
        """Whether the model may add or delete the edge ``u -> v`` of ``category``."""
        return u not in self.nodes and not (v in self.nodes and category in self.attaching)

    def __bool__(self) -> bool:
        return bool(self.nodes or self.kept)


NO_LOCKS = Locks()


@dataclass
class _Graph:
    nodes: dict[str, str] = field(default_factory=dict)  # id -> category, in order
    edges: dict[tuple[str, str], set[str]] = field(default_factory=dict)
    fixed_nodes: set[str] = field(default_factory=set)
    fixed_pairs: set[tuple[str, str]] = field(default_factory=set)

    @classmethod
    def of(cls, g: KeyframeDescription) -> _Graph:
        fixed_pairs = {(e.source, e.target) for e in g.edges if e.fixed}
        fixed_nodes = {n.id for n in g.nodes if n.fixed} | {x for pair in fixed_pairs for x in pair}
        return cls({n.id: n.category for n in g.nodes}, {(e.source, e.target): set(e.categories) for e in g.edges},
                   fixed_nodes, fixed_pairs)

    def keyframe(self) -> KeyframeDescription:
        return KeyframeDescription(
            tuple(Node(i, c, i in self.fixed_nodes) for i, c in self.nodes.items()),
            tuple(Edge(s, t, frozenset(c), (s, t) in self.fixed_pairs) for (s, t), c in self.edges.items() if c))

    def copy(self) -> _Graph:
        return _Graph(dict(self.nodes), {k: set(v) for k, v in self.edges.items()}, set(self.fixed_nodes),
                      set(self.fixed_pairs))


class Sampler:
    """Draws sequences from ``model`` for one label; ``rng`` a seed or ``numpy.random.Generator``."""

    def __init__(self, model, label: str, rng=None, temperature: float = 1.0, restrict: bool = True):
        model = InferenceModel.of(model)  # numpy (generator.inference): a checkpoint's, or a torch model's weights
        vocabulary = model.vocabulary
        if label not in vocabulary.label_index:
            raise GenerationError(f"unknown activity label {label!r}; this model knows: "
                                  f"{', '.join(repr(x) for x in vocabulary.labels)}")
        if not temperature > 0:
            raise GenerationError(f"temperature must be positive, got {temperature}")
        self.model = model
        self.vocabulary = vocabulary
        self.label = label
        self.label_index = np.array([vocabulary.label_index[label]], dtype=np.int64)
        self.rng = np.random.default_rng(rng)
        self.temperature = temperature
        self.H = model.config.hidden
        n_nodes, n_edges = model.n_node_categories, model.n_edge_categories
        self.node_allowed = np.ones(n_nodes, dtype=bool)
        self.restrict = restrict
        if restrict:
            self.node_allowed[:] = False
            for c in vocabulary.categories_of(label):
                self.node_allowed[vocabulary.node_index[c]] = True
        self.support = support_by_pair(vocabulary, vocabulary.venue_of(label))
        self.rules = model.rules.get(vocabulary.venue_of(label))  # the spec's, part of the model: always applied
        self.foreign = None if self.rules is None else foreign_barred(self.rules, vocabulary.node_categories)
        # restricted: no more nodes of a category than one training keyframe of the label holds (no bound where the
        # checkpoint has none); in the vocabulary's order, as the add-nodes mask is
        self.most = vocabulary.most_of(label) if restrict else {}
        self._bounds = [(c, self.most.get(c, math.inf)) for c in vocabulary.node_categories]
        self.signature_rules = {c: vocabulary.signatures_of(c) for c in vocabulary.node_categories}
        self.co_target_rules = {c: vocabulary.co_targets_of(c) for c in vocabulary.node_categories}
        self._signature_fits: dict[tuple, bool] = {}  # (category, signature, the node's signatures) -> _fits' test
        self.n_edges = n_edges
        self.counter = 0
        # every id this sampler has seen or made: a new node never takes the id of one that left earlier
        self.used_ids: set[str] = set()
        self._edge_table = self.model.edge_table()  # the model's Eq. 2 table: the same for every graph

    # -- checks -------------------------------------------------------------------------------------

    def check(self, g: KeyframeDescription, where: str) -> None:
        """A partial graph must use known categories of the right kind, and fixed nodes the label can use."""
        vocabulary = self.vocabulary
        for node in g.nodes:
            if node.category not in vocabulary.node_index:
                raise GenerationError(f"{where}: node {node.id!r} has category {node.category!r}, which this model "
                                      f"does not know; known: {', '.join(vocabulary.node_categories)}")
            if node.fixed and not self.node_allowed[vocabulary.node_index[node.category]]:
                raise GenerationError(f"{where}: fixed node {node.id!r} ({node.category!r}) never takes part in "
                                      f"{self.label!r} in the training data; the label uses: "
                                      f"{', '.join(vocabulary.categories_of(self.label))}")
        for edge in g.edges:
            kinds = vocabulary.statuses if edge.is_self else vocabulary.interactions
            for c in sorted(edge.categories):
                if c not in kinds:
                    what = "status (self edge)" if edge.is_self else "interaction"
                    raise GenerationError(f"{where}: edge {edge.source} -> {edge.target} has category {c!r}, which "
                                          f"is not a known {what}; known: {', '.join(kinds)}")

    # -- one graph's states ----------------------------------------------------------------------------

    def _propagate(self, g: _Graph, new_states: dict[str, np.ndarray] | None = None):
        union = GraphUnion(self.vocabulary)
        rows = union.add(g.nodes, g.edges)
        t = union.arrays()
        h = self.model.node_states(t["categories"])  # a new array (numpy's fancy indexing copies)
        if new_states:
            h[[rows[n] for n in new_states]] = np.stack(list(new_states.values()))
        h = self.model.propagate(h, t["source"], t["target"], t["features"], self._edge_table)
        return h, self.model.summarise(h, t["graph"], 1)[0], rows

    def _query(self, summary, s, memory):
        return np.concatenate([summary, s, memory])[None, None, :]

    def _choose(self, scores: np.ndarray, invalid: np.ndarray) -> tuple[int, float]:
        """Sample an index of ``scores`` (1-D float32) where not ``invalid`` (a boolean array); returns it and its
        log-probability (a log-softmax in float64, as torch's ``log_softmax(x.double())``)."""
        if self.temperature != 1.0:  # x / 1.0 is x: the same logits without the division
            scores = scores / np.float32(self.temperature)
        x = scores.astype(np.float64)
        x[invalid] = -np.inf
        x -= x.max()
        logp = x - np.log(np.exp(x).sum())
        p = np.exp(logp)
        # numpy's Generator.choice(len(p), p=q) without its checks: the same cumulative sum, normalisation and one
        # uniform draw searched on the right, so the same index for the same seed
        cdf = (p / p.sum()).cumsum()
        cdf /= cdf[-1]
        index = int(cdf.searchsorted(self.rng.random(), side="right"))
        return index, float(logp[index])

    def _new_id(self, g: _Graph, category: str) -> str:
        stem = re.sub(r"[^a-z0-9]+", "-", category.lower()).strip("-") or "node"
        while True:
            self.counter += 1
            candidate = f"{stem}-{self.counter}"
            if candidate not in g.nodes and candidate not in self.used_ids:
                self.used_ids.add(candidate)
                return candidate

    # -- a transition ---------------------------------------------------------------------------------

    def transition(self, g: _Graph, s: np.ndarray, forced: Sequence[Decision] = (),
                   arrivals: bool = True, locks: Locks = NO_LOCKS, propagated=None) -> tuple[_Graph, float, list]:
        """G_{k+1} from G_k: the four modules, ``forced`` decisions first in their modules. ``arrivals``: new nodes
        must arrive one of the ways their category does (not for the first keyframe, which sets the scene).
        ``locks``: what the model's own decisions may not touch (forced decisions may). ``propagated``: ``g``'s
        :meth:`_propagate` already made (the temporal step's); a module whose graph is the one before it (nothing
        deleted) reuses its states rather than propagating the same graph again — the same numbers."""
        model, H = self.model, self.H
        g = g.copy()
        logp_total, taken = 0.0, []
        forced_by = {kind: [d for d in forced if isinstance(d, kind)] for kind in (DeleteNode, DeleteEdge, AddNode,
                                                                                     AddEdge)}
        # (1) delete nodes
        h, summary, rows = propagated if propagated is not None else self._propagate(g)
        order = list(g.nodes)
        memory = np.zeros(H, dtype=np.float32)
        deleted: set[str] = set()
        for d in forced_by[DeleteNode]:
            deleted.add(d.node)
            memory = memory + h[rows[d.node]]
            taken.append(d)
        h_nodes = h[[rows[n] for n in order]] if order else np.zeros((0, H), dtype=np.float32)
        blocked = np.array([False] + [n in g.fixed_nodes or n in deleted or n in locks.nodes or n in locks.kept
                                      for n in order])
        node_keys = model.delete_node_keys(h_nodes[None])  # the same every step: made once
        for _ in range(MAX_STEPS):
            if blocked[1:].all():
                break
            scores = model.delete_node_scores_of(self._query(summary, s, memory), node_keys)[0, 0]
            index, logp = self._choose(scores, blocked)
            logp_total += logp
            if index == 0:
                break
            node = order[index - 1]
            deleted.add(node)
            blocked[index] = True
            memory = memory + h_nodes[index - 1]
            taken.append(DeleteNode(node))
        for node in deleted:
            del g.nodes[node]
        g.edges = {pair: c for pair, c in g.edges.items() if pair[0] in g.nodes and pair[1] in g.nodes}
        g.fixed_pairs = {pair for pair in g.fixed_pairs if pair in g.edges}

        # (2) delete edges (a stored category; the reverse is implicit and goes with it)
        if deleted:
            h, summary, rows = self._propagate(g)
        candidates = stored_edges(g.edges)
        memory = np.zeros(H, dtype=np.float32)
        if candidates:
            keys = model.delete_edge_keys_of(h[[rows[u] for u, _, _ in candidates]],
                                             h[[rows[v] for _, v, _ in candidates]],
                                             np.array([self.vocabulary.edge_index[c] for _, _, c in candidates]))
        blocked = np.array([False] + [(u, v) in g.fixed_pairs or not locks.allows(u, v, c) for u, v, c in candidates])
        delete_state = None if self.rules is None else DeleteState(self.rules, g.nodes, g.edges)
        for d in forced_by[DeleteEdge]:
            if (d.source, d.target, d.category) not in candidates:
                if {d.source, d.target} & deleted:  # gone with a node deleted in module 1
                    continue
                raise GenerationError(f"a forced decision deletes {d.category!r} from {d.source} -> {d.target}, "
                                      "which the graph does not have")
            if (d.source, d.target) in g.fixed_pairs:
                raise GenerationError(f"a forced decision deletes {d.category!r} from the fixed edge {d.source} -> "
                                      f"{d.target}")
            i = candidates.index((d.source, d.target, d.category))
            blocked[i + 1] = True
            memory = memory + keys[i]
            if delete_state is not None:
                delete_state.remove(candidates[i])
            taken.append(d)
        if candidates:
            edge_keys = model.delete_edge_table(keys[None])  # STOP's key and the candidates': made once
        for _ in range(edge_budget(len(g.nodes))):
            if blocked[1:].all():
                break
            mask = blocked
            if delete_state is not None and delete_state.must_continue(candidates, blocked[1:]):
                mask = blocked.copy()  # the spec's rules (generator.rules), as in training
                mask[0] = True
            index, logp = self._choose(model.delete_edge_scores_of(self._query(summary, s, memory), edge_keys)[0, 0],
                                       mask)
            logp_total += logp
            if index == 0:
                break
            blocked[index] = True
            memory = memory + keys[index - 1]
            if delete_state is not None:
                delete_state.remove(candidates[index - 1])
            taken.append(DeleteEdge(*candidates[index - 1]))
        undone = []
        chosen = {(d.source, d.target, d.category) for d in taken if isinstance(d, DeleteEdge)}
        for u, v, c in candidates:
            if (u, v, c) in chosen and (u, v) not in g.fixed_pairs:
                g.edges[(u, v)].discard(c)
                undone.append((u, v, c))
        g.edges = {pair: c for pair, c in g.edges.items() if c}

        # (3) add nodes
        if undone:
            h, summary, rows = self._propagate(g)
        memory = np.zeros(H, dtype=np.float32)
        new_states: dict[str, np.ndarray] = {}

        def add(node: str, category: str, memory):
            query = self._query(summary, s, memory)[0, 0]
            c = np.array(self.vocabulary.node_index[category])  # 0-d: an index, as torch's embedding takes it
            new_states[node] = model.new_node_state(c, query)
            g.nodes[node] = category
            return memory + model.node_states(c)

        for d in forced_by[AddNode]:
            self.used_ids.add(d.node)
            memory = add(d.node, d.category, memory)
            taken.append(d)
        invalid = np.concatenate([[False], ~self.node_allowed])
        if self.rules is not None:  # the categories of the venue's spec only (generator.rules), as in training
            invalid[1:] |= self.foreign
        added_here: list[str] = [d.node for d in forced_by[AddNode]]
        for _ in range(MAX_STEPS):
            scores = model.add_node_scores(self._query(summary, s, memory))[0, 0]
            barred = invalid.copy()
            if len(g.nodes) >= MAX_NODES:
                barred[1:] = True
            if self.most:  # the most of a category the label's training keyframes hold (a serve food: one table)
                held = Counter(g.nodes.values())
                barred[1:] |= np.array([held[c] >= bound for c, bound in self._bounds])
            if self.rules is not None and arrivals:  # the spec's rules (generator.rules), as in training
                barred[1:] |= entry_barred(self.rules, self.vocabulary.node_categories, g.nodes, g.edges, added_here,
                                           self.support)
            index, logp = self._choose(scores, barred)
            logp_total += logp
            if index == 0:
                break
            category = self.vocabulary.node_categories[index - 1]
            node = self._new_id(g, category)
            memory = add(node, category, memory)
            added_here.append(node)
            taken.append(AddNode(node, category))

        # (4) add edges: the supported candidates one by one, all others together as OTHER (generator.model)
        if new_states:
            h, summary, rows = self._propagate(g, new_states)
        memory = np.zeros(H, dtype=np.float32)
        excluded = set(stored_edges(g.edges)) | set(undone)
        candidates, n_other = add_edge_candidates(self.vocabulary, self.support, g.nodes, excluded, self.rules)
        state = None if self.rules is None else RuleState(self.rules, dict(g.nodes), g.edges,
                                                          list(new_states) if arrivals else ())
        index_of = {t: i for i, t in enumerate(candidates)}
        keys = self._edge_keys(candidates, h, rows)
        blocked = np.array([False, self.restrict or n_other == 0 or bool(locks)]
                           + [not locks.allows(*t) for t in candidates])
        other_taken: set[tuple[str, str, str]] = set()

        def add_edge(triple, memory):
            g.edges.setdefault((triple[0], triple[1]), set()).add(triple[2])
            i = index_of.get(triple)
            key = keys[i] if i is not None else self._edge_keys([triple], h, rows)[0]
            return memory + key

        for d in forced_by[AddEdge]:
            triple = (d.source, d.target, d.category)
            if triple in index_of:
                blocked[2 + index_of[triple]] = True
            elif triple not in excluded and triple not in other_taken:
                other_taken.add(triple)
                n_other -= 1
                blocked[1] = blocked[1] or n_other == 0
            memory = add_edge(triple, memory)
            if state is not None:
                state.add(triple)
            taken.append(d)
        arrived = [n for n in new_states if arrivals]
        # restricted: candidates that do not fit (_fits), per end node; every node's signatures and interaction
        # targets, kept up to date as edges are added (this module only adds)
        unfit, by_node, changed = None, {}, set()
        present: dict[str, set] = {}
        targets: dict[str, dict[str, set[str]]] = {}
        frozen: dict[str, frozenset] = {}
        table = model.add_edge_table(keys[None])  # STOP's, OTHER's and the candidates' keys: made once
        for _ in range(edge_budget(len(g.nodes))):
            mask = blocked.copy()
            if state is not None:  # the spec's rules (generator.rules), as in training
                barred = state.barred_mask(candidates)
                mask[2:] |= barred
                mask[0] |= state.must_continue(candidates, barred)
            if self.restrict:  # the learned structure: signatures that go together, ways of arriving
                # a candidate's fit depends on its two ends only: recomputed where an added edge touched one
                if unfit is None:
                    present, targets = self._all_signatures(g), self._out_targets(g)
                    unfit = np.array([not self._fits(g, t, present, targets, frozen) for t in candidates], dtype=bool)
                    for i, (u, v, _) in enumerate(candidates):
                        by_node.setdefault(u, []).append(i)
                        if v != u:
                            by_node.setdefault(v, []).append(i)
                else:
                    for node in changed:
                        frozen.pop(node, None)
                    for i in sorted({i for node in changed for i in by_node.get(node, ())}):
                        unfit[i] = not self._fits(g, candidates[i], present, targets, frozen)
                changed.clear()
                mask[2:] |= unfit
                mask[0] |= self._must_continue(g, arrived, candidates, mask)
            if mask[1:].all():
                break
            scores = model.add_edge_scores_of(self._query(summary, s, memory), table)[0, 0]
            index, logp = self._choose(scores, mask)
            if index == 0:
                logp_total += logp
                break
            if index == 1:  # OTHER: uniform among the candidates off the support (that the spec allows)
                pool = self._off_support(g, excluded | other_taken, index_of)
                triple = pool[int(self.rng.integers(len(pool)))]
                logp -= float(np.log(n_other))
                other_taken.add(triple)
                n_other -= 1
                blocked[1] = n_other == 0
            else:
                triple = candidates[index - 2]
                blocked[index] = True
            logp_total += logp
            memory = add_edge(triple, memory)
            changed.update(triple[:2])
            if unfit is not None:
                self._add_signature(triple, present, targets)
            if state is not None:
                state.add(triple)
            taken.append(AddEdge(*triple))
        return g, logp_total, taken

    def _fits(self, g: _Graph, triple: tuple[str, str, str], present: dict[str, set],
              targets: dict[str, dict[str, set[str]]] | None = None, frozen: dict[str, frozenset] | None = None,
              ) -> bool:
        """Whether adding ``triple`` keeps both ends within the signatures their categories carry in training,
        and the source's interactions that always share a target on one target; ``present``: every node's
        signatures now (:meth:`_all_signatures`), ``targets`` every node's interaction targets
        (:meth:`_out_targets`); ``frozen``: a cache of ``present``'s sets frozen, per node (the caller drops a
        node's entry when its signatures change)."""
        u, v, c = triple
        if u != v and targets is not None:
            pairs = self.co_target_rules[g.nodes[u]]
            if pairs:
                for other, where in targets.get(u, {}).items():
                    if other != c and frozenset((c, other)) in pairs and where != {v}:
                        return False
        ends = [(u, ("self", c))] if u == v else [(u, ("out", c)), (v, ("in", c))]
        for node, sig in ends:
            here = present.get(node, ())
            if frozen is None:
                signatures = frozenset(here)
            elif (signatures := frozen.get(node)) is None:
                signatures = frozen[node] = frozenset(here)
            key = (g.nodes[node], sig, signatures)
            fits = self._signature_fits.get(key)
            if fits is None:  # a node's category and signatures decide it: the same answer for every node alike
                repeated, together = self.signature_rules[key[0]]
                fits = not (sig in here and sig not in repeated) and not any(
                    other != sig and frozenset((other, sig)) not in together for other in here)
                if len(self._signature_fits) > 100_000:
                    self._signature_fits.clear()
                self._signature_fits[key] = fits
            if not fits:
                return False
        return True

    @staticmethod
    def _out_targets(g: _Graph) -> dict[str, dict[str, set[str]]]:
        """Per node, per outgoing interaction category, its targets."""
        out: dict[str, dict[str, set[str]]] = {}
        for (s, t), categories in g.edges.items():
            if s != t:
                for c in categories:
                    out.setdefault(s, {}).setdefault(c, set()).add(t)
        return out

    @staticmethod
    def _add_signature(triple: tuple[str, str, str], present: dict[str, set[tuple[str, str]]],
                       targets: dict[str, dict[str, set[str]]]) -> None:
        """:meth:`_all_signatures` and :meth:`_out_targets` after adding ``triple`` to the graph they were made
        of (the same sets as making them again)."""
        u, v, c = triple
        if u == v:
            present.setdefault(u, set()).add(("self", c))
        else:
            present.setdefault(u, set()).add(("out", c))
            present.setdefault(v, set()).add(("in", c))
            targets.setdefault(u, {}).setdefault(c, set()).add(v)

    @staticmethod
    def _all_signatures(g: _Graph) -> dict[str, set[tuple[str, str]]]:
        out: dict[str, set[tuple[str, str]]] = {}
        for (s, t), categories in g.edges.items():
            if s == t:
                out.setdefault(s, set()).update(("self", c) for c in categories)
            else:
                out.setdefault(s, set()).update(("out", c) for c in categories)
                out.setdefault(t, set()).update(("in", c) for c in categories)
        return out

    def _arrived_well(self, g: _Graph, node: str) -> bool:
        ways = self.vocabulary.introductions_of(g.nodes[node])
        if not ways:
            return True
        for (s, t), categories in g.edges.items():
            if s != t and node in (s, t):
                other, direction = (t, "out") if s == node else (s, "in")
                if any((direction, c, g.nodes[other]) in ways for c in categories):
                    return True
        return False

    def _must_continue(self, g: _Graph, arrived: list[str], candidates, mask) -> bool:
        """STOP is barred while a node added in this transition has not arrived one of its category's ways and a
        remaining candidate would give it one (items do not appear from nowhere)."""
        for node in arrived:
            if self._arrived_well(g, node):
                continue
            ways = self.vocabulary.introductions_of(g.nodes[node])
            for i, (u, v, c) in enumerate(candidates):
                if mask[2 + i] or node not in (u, v) or u == v:
                    continue
                way = ("out", c, g.nodes[v]) if u == node else ("in", c, g.nodes[u])
                if way in ways:
                    return True
        return False

    def _edge_keys(self, triples, h, rows) -> np.ndarray:
        if not triples:
            return np.zeros((0, self.H), dtype=np.float32)
        return self.model.add_edge_keys_of(h[[rows[u] for u, _, _ in triples]], h[[rows[v] for _, v, _ in triples]],
                                           np.array([self.vocabulary.edge_index[c] for _, _, c in triples]))

    def _off_support(self, g: _Graph, excluded, supported) -> list[tuple[str, str, str]]:
        """Every valid (source, target, category) off the support, in node order then category."""
        out = []
        for u in g.nodes:
            for v in g.nodes:
                for c in (self.vocabulary.statuses if u == v else self.vocabulary.interactions):
                    triple = (u, v, c)
                    if triple not in excluded and triple not in supported and (
                            self.rules is None or (g.nodes[u], g.nodes[v], c) in self.rules.allowed):
                        out.append(triple)
        return out

    def _transition_with_arrivals(self, g: _Graph, s: np.ndarray, forced, arrivals: bool, locks: Locks = NO_LOCKS,
                                  propagated=None):
        """A transition whose new nodes all arrived a learned way (restricted sampling): rejection, up to
        :data:`RETRIES` draws, so the result is the model's transition conditioned on that; if every draw
        fails, the last one without the nodes that did not arrive properly (and their edges)."""
        for _ in range(RETRIES if self.restrict and arrivals else 1):
            g_next, logp, taken = self.transition(g, s, forced, arrivals, locks, propagated)
            if not (self.restrict and arrivals):
                return g_next, logp, taken
            stray = {d.node for d in taken if isinstance(d, AddNode) and d not in forced
                     and not self._arrived_well(g_next, d.node)}
            if not stray:
                return g_next, logp, taken
        for node in stray:
            del g_next.nodes[node]
        g_next.edges = {pair: c for pair, c in g_next.edges.items() if not stray & set(pair)}
        taken = [d for d in taken if not (isinstance(d, AddNode) and d.node in stray)
                 and not (isinstance(d, AddEdge) and stray & {d.source, d.target})]
        return g_next, logp, taken

    # -- a sequence ----------------------------------------------------------------------------------

    def sample(self, max_keyframes: int = 20, init: KeyframeDescription | None = None,
               history: Sequence[KeyframeDescription] = (), forced: Sequence[Decision] = (),
               locks: Locks = NO_LOCKS, terminate: bool = True) -> SampleResult:
        """See :meth:`_sample`. Every caller (``snippet run``, ``generate``, ``play``) samples through here; the
        arithmetic is numpy's (:mod:`generator.inference`), so sampling imports no torch and starts no thread pool."""
        return self._sample(max_keyframes, init, history, forced, locks, terminate)

    def _sample(self, max_keyframes: int = 20, init: KeyframeDescription | None = None,
                history: Sequence[KeyframeDescription] = (), forced: Sequence[Decision] = (),
                locks: Locks = NO_LOCKS, terminate: bool = True) -> SampleResult:
        """A sequence of at most ``max_keyframes`` keyframes after ``history`` (which it does not repeat).

        ``init``: a partial first keyframe (see the module docstring). ``history`` with ``forced``: continue
        a sequence, the next transition starting with the ``forced`` decisions (section 7.3). ``locks``: in
        every transition (:class:`Locks`). ``terminate=False``: f_termin is not consulted, the sequence runs to
        ``max_keyframes`` (an interactive step always makes its keyframe).
        """
        if max_keyframes < 1:
            raise GenerationError(f"max keyframes must be at least 1, got {max_keyframes}")
        model = self.model
        state = model.start(1)
        g = _Graph()
        first_forced: list[Decision] = list(forced)
        for k, frame in enumerate(history):
            self.check(frame, f"keyframe {k + 1}")
            self.used_ids.update(node.id for node in frame.nodes)
            _, summary, _ = self._propagate(g)
            _, state = model.step(summary[None], self.label_index, state)
            g = _Graph.of(frame)
        if init is not None:
            self.check(init, "the partial graph")
            self.used_ids.update(node.id for node in init.nodes)
            if history:
                raise GenerationError("a partial graph starts a sequence; it cannot follow history")
            first_forced = ([AddNode(n.id, n.category) for n in init.nodes]
                            + [AddEdge(e.source, e.target, c) for e in init.edges for c in sorted(e.categories)])
        keyframes, decisions, total = [], [], 0.0
        stopped = "max keyframes"
        for k in range(max_keyframes):
            propagated = self._propagate(g)
            s, state = model.step(propagated[1][None], self.label_index, state)
            stop = float(sigmoid(model.stop_logit(s) / np.float32(self.temperature))[0])
            # a sequence has at least one keyframe, and forced decisions (a player's move) always make one
            if terminate and (k > 0 or (history and not first_forced)) and self.rng.random() < stop:
                total += float(np.log(stop))
                stopped = "terminated"
                break
            total += float(np.log1p(-stop))
            g_next, logp, taken = self._transition_with_arrivals(g, s[0], first_forced if k == 0 else (),
                                                                 arrivals=k > 0 or bool(history), locks=locks,
                                                                 propagated=propagated)
            if init is not None and k == 0:
                g_next.fixed_nodes |= {n.id for n in init.nodes if n.fixed}
                g_next.fixed_pairs |= {(e.source, e.target) for e in init.edges if e.fixed}
                g_next.fixed_nodes |= {x for pair in g_next.fixed_pairs for x in pair}
            total += logp
            keyframes.append(g_next.keyframe())
            decisions.append(taken)
            g = g_next
        return SampleResult(keyframes, total, decisions, stopped)


def generate(model, label: str, *, rng=None, temperature: float = 1.0, max_keyframes: int = 20,
             init: KeyframeDescription | None = None, restrict: bool = True, locks: Locks = NO_LOCKS) -> SampleResult:
    """One sequence for ``label`` (see :class:`Sampler`)."""
    return Sampler(model, label, rng, temperature, restrict).sample(max_keyframes, init, locks=locks)
