"""The keyframe description generator (section 5): a DGMG-style model that edits G_k into G_{k+1}.

Parts, by the paper's equations:

- Node states start from the node category embedding x_v (new nodes from ``f_init``, section 5.2 (3)).
- Edge features, Eq. 2: the categories on one directed pair are aggregated as
  ``h_(u,v) = Σ_e σ(g_e(x_e)) ⊙ f_e(x_e)``; each interaction has a second embedding for its reverse
  ``f_ia(e)``, which message passing sends the other way.
- Message passing, Eq. 1: T rounds (``config.rounds``, 3 by default) of
  ``a_v = Σ_(u,v) f_msg(h_u, h_v, h_(u,v))`` and ``h_v ← GRU(a_v, h_v)``, own parameters per round.
- Graph summary, Eq. 4: ``h_G = Σ_v σ(g_G(h_v)) ⊙ f_G(h_v)``; the query of every module is the augmented
  summary ``[h_G, s]`` and, within a module, a memory ``m`` of what that module chose so far (below).
- Attention, Eq. 3: ``softmax_k((q W_q)(k W_k)^T / √d)`` over the candidates, with a learned key for STOP
  (the paper's "empty feature").
- Temporal signal, Eq. 5: ``s^{k+1} = LSTM(f_t(h_G^k, c), s^k)`` with c the activity label's embedding;
  ``f_termin(s^{k+1})`` decides whether G_{k+1} is made at all. ``config.temporal = False`` is the ablation
  without the temporal module: ``s^{k+1} = f_t(h_G^k, c)``, no memory of earlier keyframes. With
  ``config.residual`` (new models) the LSTM's output is added to ``f_t``'s rather than replacing it,
  ``s^{k+1} = f_t(h_G^k, c) + LSTM(f_t(h_G^k, c), s^k)``: the memory is a correction on top of what the current
  keyframe says, so the model contains the ablation (an LSTM that outputs zero) instead of having to pass the
  present through the LSTM's squashing gates.

The four modules (section 5.2), in order, each repeating until STOP: delete nodes (keys ``h_v``), delete edges
(keys ``[h_u, h_v, x_e]``), add nodes (``softmax(f_an([h_G, s, m]))`` over categories and STOP), add edges (keys
``[h_u, h_v, x_e]`` over every ordered pair: self pairs with status categories only, other pairs with
interaction categories only, existing edges excluded). Edge keys are a two-layer network of ``[h_u, h_v]``
multiplied elementwise by a per-module category embedding.

The add-edges module's candidates are many (N²·|E|, over a thousand for a kitchen) but few are ever used:
about 6% of them are (source category, target category, edge category) triples seen in training. Those are
scored one by one; all the others share one OTHER candidate, within which the choice is uniform. This is the
paper's remark on too many keys (section 5.2) made exact: it is still a distribution over every candidate
(a test sequence with an unseen triple has a finite NLL), at a twentieth of the cost.

The venue spec's rules (:mod:`generator.rules`) are part of the distribution: what they bar has probability
zero in training and in sampling alike (``rules``, per venue; empty for a model trained without them).

One deliberate simplification of DGMG, for speed: node states are propagated once when each module starts
(four times per transition) rather than after every decision; within a module, the decisions already taken
reach later ones through the memory m (the sum of the chosen keys) and the chosen candidates are masked.
With teacher forcing every module's starting graph is known in advance, so training propagates all of them
in one batched pass (:mod:`generator.encoding`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import torch
from torch import nn

from generator.config import MAX_HIDDEN, MAX_ROUNDS, MAX_VOCABULARY, ModelConfig  # noqa: F401 - re-exported
from generator.rules import SpecRules
from generator.vocabulary import GeneratorVocabulary


def mlp(inputs: int, hidden: int, outputs: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inputs, hidden), nn.ReLU(), nn.Linear(hidden, outputs))


class PairKeys(nn.Module):
    """Keys of (u, v, e) candidates: ``pair(h_u, h_v) ⊙ x_e`` with ``pair`` a two-layer network."""

    def __init__(self, hidden: int, n_edge_categories: int):
        super().__init__()
        self.source = nn.Linear(hidden, hidden)
        self.target = nn.Linear(hidden, hidden, bias=False)
        self.out = nn.Linear(hidden, hidden)
        self.category = nn.Embedding(n_edge_categories, hidden)

    def pairs(self, h_u: torch.Tensor, h_v: torch.Tensor) -> torch.Tensor:
        """``(..., H)`` pair features of matching rows."""
        return self.out(torch.relu(self.source(h_u) + self.target(h_v)))


class GraphGenerator(nn.Module):
    """The generator's parameters and its differentiable parts; sampling is :mod:`generator.sampling`."""

    def __init__(self, vocabulary: GeneratorVocabulary, config: ModelConfig | None = None,
                 rules: Mapping[str, SpecRules] | None = None):
        super().__init__()
        config = config or ModelConfig()
        self.vocabulary = vocabulary
        self.config = config
        self.rules: dict[str, SpecRules] = dict(rules or {})  # per venue: the spec's rules it is trained under
        H = config.hidden
        n_nodes, n_edges = len(vocabulary.node_categories), vocabulary.n_edge_categories
        self.n_node_categories, self.n_edge_categories = n_nodes, n_edges
        self.node_embedding = nn.Embedding(n_nodes, H)
        self.edge_embedding = nn.Embedding(2 * n_edges, H)  # [forward categories, reverse categories]
        self.edge_gate, self.edge_feature = nn.Linear(H, H), nn.Linear(H, H)  # Eq. 2
        self.messages = nn.ModuleList(mlp(3 * H, H, H) for _ in range(config.rounds))  # f_msg, Eq. 1
        self.updates = nn.ModuleList(nn.GRUCell(H, H) for _ in range(config.rounds))  # f_n
        self.summary_gate, self.summary_feature = nn.Linear(H, H), nn.Linear(H, H)  # aggr_G, Eq. 4
        self.label_embedding = nn.Embedding(len(vocabulary.labels), H)  # c
        self.combine = mlp(2 * H, H, H)  # f_t, Eq. 5
        self.temporal = nn.LSTMCell(H, H) if config.temporal else None  # f_temp
        self.initial_state = nn.Parameter(torch.zeros(2, H))  # s^0 and the LSTM's cell state, learned
        self.termination = mlp(H, H, 1)  # f_termin: logit of "stop"
        query = 3 * H  # [h_G, s, m]
        self.delete_node_query, self.delete_node_key = nn.Linear(query, H), nn.Linear(H, H)
        self.delete_edge_query, self.delete_edge_keys = nn.Linear(query, H), PairKeys(H, n_edges)
        self.add_node = mlp(query, H, n_nodes + 1)  # f_an; the last logit is STOP
        self.init_node = mlp(H + query, H, H)  # f_init(x_u, [h_G, s, m])
        self.add_edge_query, self.add_edge_keys = nn.Linear(query, H), PairKeys(H, n_edges)
        # STOP of delete nodes, delete edges and add edges, and add edges' OTHER (see add_edge_scores)
        self.stop_keys = nn.Parameter(torch.randn(4, H) * 0.1)
        self.scale = 1.0 / math.sqrt(H)

    # -- graphs -------------------------------------------------------------------------------------

    def node_states(self, categories: torch.Tensor) -> torch.Tensor:
        return self.node_embedding(categories)

    def propagate(self, h: torch.Tensor, source: torch.Tensor, target: torch.Tensor,
                  edge_features: torch.Tensor, table: torch.Tensor | None = None) -> torch.Tensor:
        """T rounds of Eq. 1 over message edges ``source -> target`` with multi-hot ``edge_features``
        ``(M, 2|E|)``; returns the node states ``(N, H)``. ``table``: :meth:`edge_table`, made once by a caller
        that propagates many graphs with the same weights (the sampler)."""
        if source.numel() == 0:
            zero = h.new_zeros(h.shape)
            for update in self.updates:
                h = update(zero, h)
            return h
        h_edge = edge_features @ (self.edge_table() if table is None else table)
        for message, update in zip(self.messages, self.updates, strict=True):
            m = message(torch.cat([h[source], h[target], h_edge], dim=1))
            a = h.new_zeros(h.shape).index_add(0, target, m)
            h = update(a, h)
        return h

    def edge_table(self) -> torch.Tensor:
        """Eq. 2 per edge category, ``(2|E|, H)``: a sum over a pair's categories is a product with it."""
        return torch.sigmoid(self.edge_gate(self.edge_embedding.weight)) * self.edge_feature(self.edge_embedding.weight)

    def summarise(self, h: torch.Tensor, graph: torch.Tensor, n_graphs: int) -> torch.Tensor:
        """``h_G`` of every graph, Eq. 4: ``(n_graphs, H)``; an empty graph's summary is zero."""
        gated = torch.sigmoid(self.summary_gate(h)) * self.summary_feature(h)
        return h.new_zeros((n_graphs, h.shape[1])).index_add(0, graph, gated)

    # -- time ----------------------------------------------------------------------------------------

    def start(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        """The temporal state before G_0: (s^0, LSTM cell state) for ``batch`` sequences."""
        return (self.initial_state[0].expand(batch, -1), self.initial_state[1].expand(batch, -1))

    def step(self, summary: torch.Tensor, labels: torch.Tensor, state):
        """Eq. 5: (s^{k+1}, next state) from h_G^k ``(B, H)``, label indices ``(B,)`` and the state."""
        x = self.combine(torch.cat([summary, self.label_embedding(labels)], dim=1))
        if self.temporal is None:
            return x, state
        s, cell = self.temporal(x, state)
        return (x + s if self.config.residual else s), (s, cell)

    def stop_logit(self, s: torch.Tensor) -> torch.Tensor:
        return self.termination(s).squeeze(-1)

    # -- modules (scores before masking; the last axis is [STOP, candidates...]) ------------------------

    # Each scoring module is its keys (made once per module: they do not change within it) and the scores of a
    # query against them (every step); the sampler calls the two apart, teacher forcing together.

    def delete_node_scores(self, query: torch.Tensor, h_candidates: torch.Tensor) -> torch.Tensor:
        """``query (R, S, 3H)``, candidate node states ``(R, N, H)`` → ``(R, S, 1 + N)``."""
        return self.delete_node_scores_of(query, self.delete_node_keys(h_candidates))

    def delete_node_keys(self, h_candidates: torch.Tensor) -> torch.Tensor:
        """``(R, N, H)`` candidate node states → ``(R, 1 + N, H)``: STOP's key, then the candidates'."""
        return torch.cat([self.stop_keys[0].expand(h_candidates.shape[0], 1, -1),
                          self.delete_node_key(h_candidates)], dim=1)

    def delete_node_scores_of(self, query: torch.Tensor, keys: torch.Tensor) -> torch.Tensor:
        """``query (R, S, 3H)`` against :meth:`delete_node_keys` ``(R, 1 + N, H)`` → ``(R, S, 1 + N)``."""
        return torch.einsum("rsh,rnh->rsn", self.delete_node_query(query), keys) * self.scale

    def delete_node_memory(self, h_chosen: torch.Tensor) -> torch.Tensor:
        return h_chosen

    def delete_edge_keys_of(self, h_u: torch.Tensor, h_v: torch.Tensor, categories: torch.Tensor) -> torch.Tensor:
        return self.delete_edge_keys.pairs(h_u, h_v) * self.delete_edge_keys.category(categories)

    def delete_edge_scores(self, query: torch.Tensor, keys: torch.Tensor) -> torch.Tensor:
        """``query (R, S, 3H)``, candidate edge keys ``(R, E, H)`` → ``(R, S, 1 + E)``."""
        return self.delete_edge_scores_of(query, self.delete_edge_table(keys))

    def delete_edge_table(self, keys: torch.Tensor) -> torch.Tensor:
        """Candidate edge keys ``(R, E, H)`` → ``(R, 1 + E, H)``: STOP's key first."""
        return torch.cat([self.stop_keys[1].expand(keys.shape[0], 1, -1), keys], dim=1)

    def delete_edge_scores_of(self, query: torch.Tensor, table: torch.Tensor) -> torch.Tensor:
        """``query (R, S, 3H)`` against :meth:`delete_edge_table` ``(R, 1 + E, H)`` → ``(R, S, 1 + E)``."""
        return torch.einsum("rsh,reh->rse", self.delete_edge_query(query), table) * self.scale

    def add_node_scores(self, query: torch.Tensor) -> torch.Tensor:
        """``(..., 3H)`` → ``(..., 1 + n_node_categories)``: STOP first, like the attention modules."""
        logits = self.add_node(query)
        return torch.cat([logits[..., -1:], logits[..., :-1]], dim=-1)

    def new_node_state(self, categories: torch.Tensor, query: torch.Tensor) -> torch.Tensor:
        """f_init(x_u, h*_G), section 5.2 (3)."""
        return self.init_node(torch.cat([self.node_embedding(categories), query], dim=-1))

    def add_edge_keys_of(self, h_u: torch.Tensor, h_v: torch.Tensor, categories: torch.Tensor) -> torch.Tensor:
        return self.add_edge_keys.pairs(h_u, h_v) * self.add_edge_keys.category(categories)

    def add_edge_scores(self, query: torch.Tensor, keys: torch.Tensor) -> torch.Tensor:
        """``query (R, S, 3H)``, keys of the supported candidates ``(R, K, H)`` → ``(R, S, 2 + K)``: STOP, OTHER
        (every candidate off the support, together), then the candidates."""
        return self.add_edge_scores_of(query, self.add_edge_table(keys))

    def add_edge_table(self, keys: torch.Tensor) -> torch.Tensor:
        """Keys of the supported candidates ``(R, K, H)`` → ``(R, 2 + K, H)``: STOP's and OTHER's first."""
        return torch.cat([self.stop_keys[2:4].expand(keys.shape[0], 2, -1), keys], dim=1)

    def add_edge_scores_of(self, query: torch.Tensor, table: torch.Tensor) -> torch.Tensor:
        """``query (R, S, 3H)`` against :meth:`add_edge_table` ``(R, 2 + K, H)`` → ``(R, S, 2 + K)``."""
        return torch.einsum("rsh,rkh->rsk", self.add_edge_query(query), table) * self.scale
