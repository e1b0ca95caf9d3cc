"""Teacher forcing (section 5.4): sequences and their decision orders as tensors, and their likelihood.

For each sequence G_1..G_K (with G_0 the empty graph) and each transition G_k → G_{k+1}, one random valid
decision order (:func:`generator.transitions.decision_sequence`) fixes the graph each module starts from:
G_k for *delete nodes*, G_k less the deleted nodes for *delete edges*, that less the deleted edges for *add
nodes*, and that plus the new nodes (no new edges yet) for *add edges*. All those graphs of a batch are one
disjoint union, propagated in one pass; the new nodes' starting states (f_init) depend on the add-nodes
module's queries, so the add-edges graphs are a second union propagated after it.

:func:`transition_nll` returns the negative log-likelihood of every transition: each module's choices and its
STOP, plus the termination decision made before the transition ("continue"), and for the last transition of
a sequence also the final "stop".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from generator.graphs import (  # noqa: F401 - re-exported: training's and the tests' names
    GraphUnion,
    add_edge_candidates,
    graph_state,
    stored_edges,
    support_by_pair,
)
from generator.model import GraphGenerator
from generator.rules import DeleteState, RuleState, SpecRules, entry_barred, foreign_barred
from generator.transitions import AddEdge, AddNode, DeleteEdge, DeleteNode, decision_sequence
from generator.vocabulary import GeneratorVocabulary
from snippet.model import KeyframeDescription

NEG = -1e9  # a masked score: exp underflows to exactly 0 after log_softmax, and 0 * NEG stays finite


@dataclass
class TeacherBatch:
    """Tensors of a batch of sequences (see the module docstring); built by :func:`encode`."""

    phase1: dict
    phase2: dict
    labels: torch.Tensor  # (B,)
    lengths: torch.Tensor  # (B,) K of each sequence
    sequence_graphs: torch.Tensor  # (B, Kmax + 1) phase-1 graph of G_0..G_K, -1 padding
    transition_sequence: torch.Tensor  # (T,)
    transition_k: torch.Tensor  # (T,)
    graph_a: torch.Tensor
    graph_b: torch.Tensor
    graph_c: torch.Tensor
    graph_d: torch.Tensor  # phase-2 graph of each transition
    dn_candidates: torch.Tensor  # (T, N) phase-1 rows, -1 padding
    dn_targets: torch.Tensor  # (T, S) 0 = STOP, j + 1 = candidate j, -1 padding
    de_u: torch.Tensor  # (T, E) phase-1 rows
    de_v: torch.Tensor
    de_category: torch.Tensor  # (T, E) edge category index, -1 padding
    de_targets: torch.Tensor
    an_targets: torch.Tensor  # (T, S) 0 = STOP, category + 1, -1 padding
    an_rows: torch.Tensor  # (T, S) phase-2 row of the node each add-node step makes, -1 otherwise
    ae_u: torch.Tensor  # (T, K) phase-2 rows of the supported candidates, then of off-support targets
    ae_v: torch.Tensor
    ae_category: torch.Tensor  # (T, K) edge category, -1 padding
    ae_hidden: torch.Tensor  # (T, K) bool: not a candidate of its own (an off-support target, or padding)
    ae_targets: torch.Tensor  # (T, S) 0 = STOP, 1 = OTHER, 2 + k = candidate k, -1 padding
    ae_chosen: torch.Tensor  # (T, S) 2 + k of the triple each step adds (also for OTHER), -1 for STOP
    ae_other: torch.Tensor  # (T, S) candidates left in OTHER at each step (0: OTHER impossible)
    ae_barred: torch.Tensor | None = None  # (T, S, 2 + K) what the spec's rules bar at each step (generator.rules)
    exempted: int = 0  # decisions of the data that a rule bars, scored as allowed
    an_barred: torch.Tensor | None = None  # (T, S, 1 + categories) the add-nodes categories the rules bar
    de_stop_barred: torch.Tensor | None = None  # (T, S) the delete-edges steps whose STOP the rules bar

    @property
    def n_transitions(self) -> int:
        return int(self.transition_sequence.numel())

    def to(self, device) -> TeacherBatch:
        """The same batch on ``device`` (a no-op on the CPU)."""
        if torch.device(device).type == "cpu":
            return self
        moved = {}
        for name, value in vars(self).items():
            if isinstance(value, dict):
                value = {k: v.to(device) if isinstance(v, torch.Tensor) else v for k, v in value.items()}
            elif isinstance(value, torch.Tensor):
                value = value.to(device)
            moved[name] = value
        return TeacherBatch(**moved)


def _pad(rows: list[list[int]], fill: int = -1, width: int | None = None) -> torch.Tensor:
    width = max([len(r) for r in rows] + [1]) if width is None else width
    out = torch.full((len(rows), width), fill, dtype=torch.long)
    for i, r in enumerate(rows):
        if r:
            out[i, :len(r)] = torch.tensor(r, dtype=torch.long)
    return out


def encode(vocabulary: GeneratorVocabulary, sequences: Sequence[tuple[Sequence[KeyframeDescription], str]],
           rng=None, orders: Sequence[Sequence[Sequence]] | None = None,
           rules: dict[str, SpecRules] | None = None) -> TeacherBatch:
    """Encode ``(keyframes, label)`` pairs with one random decision order per transition drawn from ``rng``,
    or with the given ``orders`` (per sequence, per transition, the decisions in order). ``rules``: per venue,
    the spec's rules the model is trained under (:mod:`generator.rules`): each add-edges step's barred choices."""
    rng = np.random.default_rng(rng)
    phase1, phase2 = GraphUnion(vocabulary), GraphUnion(vocabulary)
    labels, lengths, sequence_graphs = [], [], []
    t_seq, t_k, ga, gb, gc, gd = [], [], [], [], [], []
    dn_c, dn_t, de_u, de_v, de_cat, de_t, an_t, an_rows = ([] for _ in range(8))
    ae_u, ae_v, ae_cat, ae_hidden, ae_t, ae_chosen, ae_other = ([] for _ in range(7))
    ae_barred: list[list[np.ndarray]] = []
    an_barred: list[list[np.ndarray]] = []
    exempted = 0
    supports, foreign = {}, {}
    de_stop: list[list[bool]] = []
    for b, (keyframes, label) in enumerate(sequences):
        labels.append(vocabulary.label_index[label])
        lengths.append(len(keyframes))
        frames = [KeyframeDescription(()), *keyframes]
        graphs, rows_of = [], []
        for frame in frames:
            nodes, edges = graph_state(frame)
            rows_of.append(phase1.add(nodes, edges))
            graphs.append(phase1.n_graphs - 1)
        sequence_graphs.append(graphs)
        for k in range(len(keyframes)):
            decisions = (decision_sequence(frames[k], frames[k + 1], rng) if orders is None
                         else list(orders[b][k]))
            nodes, edges = graph_state(frames[k])
            t_seq.append(b)
            t_k.append(k)
            ga.append(graphs[k])
            # delete nodes, from G_k
            order = list(nodes)
            dn_c.append([rows_of[k][n] for n in order])
            dn_t.append([order.index(d.node) + 1 for d in decisions if isinstance(d, DeleteNode)] + [0])
            for d in decisions:
                if isinstance(d, DeleteNode):
                    del nodes[d.node]
                    edges = {pair: c for pair, c in edges.items() if d.node not in pair}
            # delete edges (from G_k itself when no node was deleted: the same graph, propagated once)
            if any(isinstance(d, DeleteNode) for d in decisions):
                rows = phase1.add(nodes, edges)
                gb.append(phase1.n_graphs - 1)
            else:
                rows = rows_of[k]
                gb.append(graphs[k])
            candidates = stored_edges(edges)
            de_u.append([rows[s] for s, _, _ in candidates])
            de_v.append([rows[t] for _, t, _ in candidates])
            de_cat.append([vocabulary.edge_index[c] for _, _, c in candidates])
            de_t.append([candidates.index((d.source, d.target, d.category)) + 1
                         for d in decisions if isinstance(d, DeleteEdge)] + [0])
            venue = vocabulary.venue_of(label)
            venue_rules = (rules or {}).get(venue)
            stop_rows = []
            if venue_rules is not None:  # STOP barred while a node it could mend breaks a lower bound
                delete_state = DeleteState(venue_rules, nodes, edges)
                blocked = np.zeros(len(candidates), dtype=bool)
                for target in de_t[-1]:
                    barred = delete_state.must_continue(candidates, blocked)
                    if barred and target == 0:
                        barred = False  # the data does what the rule bars: scored as allowed
                        exempted += 1
                    stop_rows.append(barred)
                    if target:
                        blocked[target - 1] = True
                        delete_state.remove(candidates[target - 1])
            de_stop.append(stop_rows)
            for d in decisions:
                if isinstance(d, DeleteEdge):
                    edges[(d.source, d.target)].discard(d.category)
            edges = {pair: c for pair, c in edges.items() if c}
            # add nodes
            if any(isinstance(d, DeleteEdge) for d in decisions):
                phase1.add(nodes, edges)
                gc.append(phase1.n_graphs - 1)
            else:
                gc.append(gb[-1])
            added = [d for d in decisions if isinstance(d, AddNode)]
            an_t.append([vocabulary.node_index[d.category] + 1 for d in added] + [0])
            venue = vocabulary.venue_of(label)
            if venue not in supports:
                supports[venue] = support_by_pair(vocabulary, venue)
            venue_rules = (rules or {}).get(venue)
            entry_rows = []
            if venue_rules is not None and venue not in foreign:
                foreign[venue] = foreign_barred(venue_rules, vocabulary.node_categories)
            for i, d in enumerate([*added, None]):
                if venue_rules is not None and (k > 0 or venue_rules.known is not None):
                    row = np.zeros(1 + len(vocabulary.node_categories), dtype=bool)
                    row[1:] = foreign[venue]
                    if k > 0:
                        row[1:] |= entry_barred(venue_rules, vocabulary.node_categories, nodes, edges,
                                                [a.node for a in added[:i]], supports[venue])
                    target = 0 if d is None else vocabulary.node_index[d.category] + 1
                    if row[target]:
                        row[target] = False  # the data does what the rule bars: scored as allowed
                        exempted += 1
                    entry_rows.append(row)
                if d is not None:
                    nodes[d.node] = d.category
            an_barred.append(entry_rows)
            # add edges, from that graph plus the new nodes
            rows = phase2.add(nodes, edges)
            gd.append(phase2.n_graphs - 1)
            an_rows.append([rows[d.node] for d in added] + [-1])
            venue = vocabulary.venue_of(label)
            if venue not in supports:
                supports[venue] = support_by_pair(vocabulary, venue)
            # an edge deleted in this transition is no candidate either: re-adding it would undo a decision
            excluded = set(stored_edges(edges)) | {(d.source, d.target, d.category) for d in decisions
                                                   if isinstance(d, DeleteEdge)}
            venue_rules = (rules or {}).get(venue)
            candidates, n_other = add_edge_candidates(vocabulary, supports[venue], nodes, excluded, venue_rules)
            index = {c: i for i, c in enumerate(candidates)}
            targets, chosen, other = [], [], []
            hidden = [False] * len(candidates)
            supported = list(candidates)
            state = None if venue_rules is None else RuleState(
                venue_rules, nodes, edges, [d.node for d in added] if k > 0 else ())
            barred_rows = []
            for d in [*decisions, None]:
                if d is not None and not isinstance(d, AddEdge):
                    continue
                triple = None if d is None else (d.source, d.target, d.category)
                if state is not None:
                    row = np.zeros(2 + len(supported), dtype=bool)
                    row[2:] = state.barred_mask(supported)
                    row[0] = state.must_continue(supported, row[2:])
                    target = 0 if triple is None else (2 + index[triple] if triple in index else None)
                    if target is not None and row[target]:
                        row[target] = False  # the data does what the rule bars: scored as allowed
                        exempted += 1
                    barred_rows.append(row)
                if triple is None:
                    break
                other.append(n_other)
                if triple in index:
                    targets.append(2 + index[triple])
                    chosen.append(2 + index[triple])
                else:  # off the support: OTHER, then uniform among n_other
                    targets.append(1)
                    chosen.append(2 + len(candidates))
                    candidates.append(triple)
                    hidden.append(True)
                    if state is not None and not state.allowed(triple):
                        other[-1] += 1  # outside the spec's pool: counted into it for this step
                        exempted += 1
                    else:
                        n_other -= 1
                if state is not None:
                    state.add(triple)
            ae_barred.append(barred_rows)
            ae_t.append(targets + [0])
            ae_chosen.append(chosen + [-1])
            ae_other.append(other + [n_other])
            ae_u.append([rows[u] for u, _, _ in candidates])
            ae_v.append([rows[v] for _, v, _ in candidates])
            ae_cat.append([vocabulary.edge_index[c] for _, _, c in candidates])
            ae_hidden.append(hidden)
    return TeacherBatch(
        phase1.tensors(), phase2.tensors(), torch.tensor(labels, dtype=torch.long),
        torch.tensor(lengths, dtype=torch.long), _pad(sequence_graphs), torch.tensor(t_seq, dtype=torch.long),
        torch.tensor(t_k, dtype=torch.long), torch.tensor(ga), torch.tensor(gb), torch.tensor(gc), torch.tensor(gd),
        _pad(dn_c), _pad(dn_t), _pad(de_u), _pad(de_v), _pad(de_cat), _pad(de_t), _pad(an_t), _pad(an_rows),
        _pad(ae_u), _pad(ae_v), _pad(ae_cat), _pad(ae_hidden, fill=1).bool(), _pad(ae_t), _pad(ae_chosen),
        _pad(ae_other, fill=0), _barred(ae_barred, _pad(ae_t).shape[1], 2 + _pad(ae_u).shape[1]),
        exempted, _barred(an_barred, _pad(an_t).shape[1], 1 + len(vocabulary.node_categories)),
        _stop_barred(de_stop, _pad(de_t).shape[1]))


def _stop_barred(rows: list[list[bool]], steps: int) -> torch.Tensor | None:
    """Each delete-edges step's barred STOP as one ``(T, steps)`` tensor (None when no STOP is ever barred)."""
    if not any(any(r) for r in rows):
        return None
    out = np.zeros((len(rows), steps), dtype=bool)
    for i, transition_rows in enumerate(rows):
        out[i, :len(transition_rows)] = transition_rows
    return torch.from_numpy(out)


def _barred(rows: list[list[np.ndarray]], steps: int, width: int) -> torch.Tensor | None:
    """The rules' barred choices of every transition and step as one ``(T, steps, width)`` tensor (None when no
    transition has rules)."""
    if not any(rows):
        return None
    out = np.zeros((len(rows), steps, width), dtype=bool)
    for i, transition_rows in enumerate(rows):
        for s, row in enumerate(transition_rows):
            out[i, s, :len(row)] = row
    return torch.from_numpy(out)


def _gather_rows(h: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``h[index]`` with -1 meaning a zero row: ``(..., H)``."""
    padded = torch.cat([h, h.new_zeros((1, h.shape[1]))], dim=0)
    return padded[torch.where(index >= 0, index, h.shape[0])]


def _exclusive_cumsum(x: torch.Tensor, dim: int = 1) -> torch.Tensor:
    return torch.cumsum(x, dim=dim) - x


def _choice_nll(scores: torch.Tensor, targets: torch.Tensor, invalid: torch.Tensor | None = None) -> torch.Tensor:
    """Sum over steps of -log p(target): ``scores (T, S, C)``, ``targets (T, S)`` with -1 padding, ``invalid``
    ``(T, C)`` or ``(T, S, C)``. Each step also excludes the candidates chosen at earlier steps (never STOP,
    which ends a module)."""
    steps = targets >= 0
    safe = targets.clamp(min=0)
    chosen = F.one_hot(safe, scores.shape[-1]).bool() & steps[..., None]
    before = _exclusive_cumsum(chosen.to(torch.int32), dim=1) > 0
    mask = before if invalid is None else before | (invalid if invalid.dim() == 3 else invalid[:, None, :])
    logp = torch.log_softmax(scores.masked_fill(mask, NEG), dim=-1)
    picked = logp.gather(-1, safe[..., None]).squeeze(-1)
    return -(picked * steps).sum(dim=1)


def transition_nll(model: GraphGenerator, batch: TeacherBatch) -> torch.Tensor:
    """The negative log-likelihood (nats) of every transition of the batch, ``(T,)``; differentiable."""
    H = model.config.hidden
    p1 = batch.phase1
    h1 = model.propagate(model.node_states(p1["categories"]), p1["source"], p1["target"], p1["features"])
    summary1 = model.summarise(h1, p1["graph"], p1["n_graphs"])

    # Eq. 5 over every sequence: s^{k+1} from h_G of G_k, k = 0..K
    B, width = batch.sequence_graphs.shape
    state = model.start(B)
    signals, stop_logits = [], []
    for k in range(width):
        s, state = model.step(_gather_rows(summary1, batch.sequence_graphs[:, k]), batch.labels, state)
        signals.append(s)
        stop_logits.append(model.stop_logit(s))
    signals = torch.stack(signals, dim=1)  # (B, Kmax + 1, H)
    stop_logits = torch.stack(stop_logits, dim=1)
    s_t = signals[batch.transition_sequence, batch.transition_k]  # (T, H)
    nll = F.softplus(stop_logits[batch.transition_sequence, batch.transition_k])  # -log(1 - p_stop): continue
    last = batch.transition_k == batch.lengths[batch.transition_sequence] - 1
    final = stop_logits[batch.transition_sequence, batch.transition_k + 1]
    nll = nll + torch.where(last, F.softplus(-final), torch.zeros_like(final))  # -log p_stop after G_K

    def queries(summary, memory):
        T, S = memory.shape[:2]
        return torch.cat([summary[:, None, :].expand(T, S, H), s_t[:, None, :].expand(T, S, H), memory], dim=-1)

    # delete nodes
    h_candidates = _gather_rows(h1, batch.dn_candidates)  # (T, N, H)
    chosen = _gather_rows(torch.cat([h1.new_zeros((1, H)), h1]), _candidate_rows(batch.dn_candidates,
                                                                                  batch.dn_targets))
    q = queries(summary1[batch.graph_a], _exclusive_cumsum(model.delete_node_memory(chosen)))
    invalid = torch.cat([torch.zeros_like(batch.dn_candidates[:, :1], dtype=torch.bool), batch.dn_candidates < 0], 1)
    nll = nll + _choice_nll(model.delete_node_scores(q, h_candidates), batch.dn_targets, invalid)

    # delete edges
    keys = model.delete_edge_keys_of(_gather_rows(h1, batch.de_u), _gather_rows(h1, batch.de_v),
                                     batch.de_category.clamp(min=0))  # (T, E, H)
    keys = keys * (batch.de_category >= 0)[..., None]
    padded_keys = torch.cat([keys.new_zeros((keys.shape[0], 1, H)), keys], dim=1)
    chosen = padded_keys.gather(1, batch.de_targets.clamp(min=0)[..., None].expand(-1, -1, H))
    chosen = chosen * (batch.de_targets > 0)[..., None]
    q = queries(summary1[batch.graph_b], _exclusive_cumsum(chosen))
    invalid = torch.cat([torch.zeros_like(batch.de_category[:, :1], dtype=torch.bool), batch.de_category < 0], 1)
    if batch.de_stop_barred is not None:  # (T, S, C): the rules' barred STOP at each step
        invalid = invalid[:, None, :].expand(-1, batch.de_targets.shape[1], -1).clone()
        invalid[:, :, 0] |= batch.de_stop_barred[:, :invalid.shape[1]]
    nll = nll + _choice_nll(model.delete_edge_scores(q, keys), batch.de_targets, invalid)

    # add nodes
    categories = (batch.an_targets - 1).clamp(min=0)
    chosen = model.node_embedding(categories) * (batch.an_targets > 0)[..., None]
    q = queries(summary1[batch.graph_c], _exclusive_cumsum(chosen))
    scores = model.add_node_scores(q)
    if batch.an_barred is not None:
        scores = scores.masked_fill(batch.an_barred[:, :scores.shape[1], :], NEG)
    steps = batch.an_targets >= 0
    logp = torch.log_softmax(scores, dim=-1).gather(-1, batch.an_targets.clamp(min=0)[..., None]).squeeze(-1)
    nll = nll - (logp * steps).sum(dim=1)

    # the new nodes' states, then add edges over the second union
    p2 = batch.phase2
    h0 = model.node_states(p2["categories"])
    made = batch.an_rows >= 0
    if made.any():
        h0 = h0.index_put((batch.an_rows[made],), model.new_node_state(categories[made], q[made]))
    h2 = model.propagate(h0, p2["source"], p2["target"], p2["features"])
    summary2 = model.summarise(h2, p2["graph"], p2["n_graphs"])
    keys = model.add_edge_keys_of(_gather_rows(h2, batch.ae_u), _gather_rows(h2, batch.ae_v),
                                  batch.ae_category.clamp(min=0))  # (T, K, H)
    padded_keys = torch.cat([keys.new_zeros((keys.shape[0], 2, H)), keys], dim=1)
    chosen = padded_keys.gather(1, batch.ae_chosen.clamp(min=0)[..., None].expand(-1, -1, H))
    chosen = chosen * (batch.ae_chosen >= 0)[..., None]
    q = queries(summary2[batch.graph_d], _exclusive_cumsum(chosen))
    scores = model.add_edge_scores(q, keys)  # (T, S, 2 + K)
    steps = batch.ae_targets >= 0
    taken = F.one_hot(batch.ae_chosen.clamp(min=0), scores.shape[-1]).bool() & (batch.ae_chosen >= 0)[..., None]
    mask = _exclusive_cumsum(taken.to(torch.int32), dim=1) > 0
    fixed_columns = torch.zeros((batch.ae_hidden.shape[0], 2), dtype=torch.bool, device=batch.ae_hidden.device)
    mask = mask | torch.cat([fixed_columns, batch.ae_hidden], dim=1)[:, None, :]
    if batch.ae_barred is not None:
        mask = mask | batch.ae_barred[:, :mask.shape[1], :mask.shape[2]]
    other_empty = F.pad((batch.ae_other == 0)[..., None], (1, scores.shape[-1] - 2))  # column 1 only
    logp = torch.log_softmax(scores.masked_fill(mask | other_empty, NEG), dim=-1)
    picked = logp.gather(-1, batch.ae_targets.clamp(min=0)[..., None]).squeeze(-1)
    uniform = torch.log(batch.ae_other.clamp(min=1).to(picked.dtype)) * (batch.ae_targets == 1)
    nll = nll - (picked * steps).sum(dim=1) + uniform.sum(dim=1)
    return nll


def _candidate_rows(candidates: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """The row (+1, 0 for none) of each step's chosen candidate: ``(T, S)``."""
    padded = torch.cat([torch.full_like(candidates[:, :1], -1), candidates], dim=1)
    rows = padded.gather(1, targets.clamp(min=0))
    return torch.where(targets > 0, rows + 1, torch.zeros_like(rows))
