"""The generator's forward pass in numpy, for sampling: :class:`GraphGenerator`'s inference parts without torch.

Sampling needs no gradient and runs a small model (hidden 64, 3 rounds) on one graph at a time, so importing torch
for it cost far more than the arithmetic (2.2 s of a `snippet run`'s 7.9 s against 0.3 s of sampling). This module
holds the same parameters, read from a checkpoint's state dict (:mod:`generator.weights`) or a torch model's, and
computes what :mod:`generator.sampling` asks of :class:`generator.model.GraphGenerator` — node states,
message passing (Eq. 1, a GRUCell per round), the edge table (Eq. 2), the graph summary (Eq. 4), the temporal step
(Eq. 5: f_t and an LSTMCell, residual or not), f_termin, the four modules' keys and scores, f_init — method for
method with the same names, shapes and meaning, in float32 as torch computes them.

Every formula is torch's own, gate order included: ``GRUCell`` (``weight_ih`` rows r, z, n)
``r = σ(W_ir x + b_ir + W_hr h + b_hr)``, ``z = σ(W_iz x + b_iz + W_hz h + b_hz)``,
``n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))``, ``h' = (1 − z) ⊙ n + z ⊙ h``; ``LSTMCell`` (rows i, f, g, o)
``c' = σ(f) ⊙ c + σ(i) ⊙ tanh(g)``, ``h' = σ(o) ⊙ tanh(c')``. Sums of float32 products are not added in torch's
order, so the scores differ from torch's in their last bits; the sampler turns them into one choice per uniform
draw, so the samples are torch's except where a draw falls within that difference of a boundary
(``tests/test_inference.py`` compares both on every shipped model; the README gives the measured agreement).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from generator.config import ModelConfig
from generator.rules import SpecRules
from generator.vocabulary import GeneratorVocabulary


def parameter_shapes(vocabulary: GeneratorVocabulary, config: ModelConfig) -> dict[str, tuple[int, ...]]:
    """Every weight of :class:`generator.model.GraphGenerator` for ``vocabulary`` and ``config``, by its state dict
    name, with its shape (the torch model's ``state_dict()``, in its order)."""
    H = config.hidden
    n_nodes, n_edges = len(vocabulary.node_categories), vocabulary.n_edge_categories
    shapes: dict[str, tuple[int, ...]] = {"initial_state": (2, H), "stop_keys": (4, H)}

    def linear(name: str, inputs: int, outputs: int, bias: bool = True) -> None:
        shapes[f"{name}.weight"] = (outputs, inputs)
        if bias:
            shapes[f"{name}.bias"] = (outputs,)

    def mlp(name: str, inputs: int, outputs: int) -> None:
        linear(f"{name}.0", inputs, H)
        linear(f"{name}.2", H, outputs)

    def cell(name: str, gates: int) -> None:
        shapes.update({f"{name}.weight_ih": (gates * H, H), f"{name}.weight_hh": (gates * H, H),
                       f"{name}.bias_ih": (gates * H,), f"{name}.bias_hh": (gates * H,)})

    def pair_keys(name: str) -> None:
        linear(f"{name}.source", H, H)
        linear(f"{name}.target", H, H, bias=False)
        linear(f"{name}.out", H, H)
        shapes[f"{name}.category.weight"] = (n_edges, H)

    shapes["node_embedding.weight"] = (n_nodes, H)
    shapes["edge_embedding.weight"] = (2 * n_edges, H)
    linear("edge_gate", H, H)
    linear("edge_feature", H, H)
    for r in range(config.rounds):
        mlp(f"messages.{r}", 3 * H, H)
    for r in range(config.rounds):
        cell(f"updates.{r}", 3)
    linear("summary_gate", H, H)
    linear("summary_feature", H, H)
    shapes["label_embedding.weight"] = (len(vocabulary.labels), H)
    mlp("combine", 2 * H, H)
    if config.temporal:
        cell("temporal", 4)
    mlp("termination", H, 1)
    query = 3 * H
    linear("delete_node_query", query, H)
    linear("delete_node_key", H, H)
    linear("delete_edge_query", query, H)
    pair_keys("delete_edge_keys")
    mlp("add_node", query, n_nodes + 1)
    mlp("init_node", H + query, H)
    linear("add_edge_query", query, H)
    pair_keys("add_edge_keys")
    return shapes


def check_weights(weights: Mapping[str, np.ndarray], vocabulary: GeneratorVocabulary, config: ModelConfig) -> None:
    """``weights`` must be exactly the model's (names, shapes, float32); else ``ValueError`` saying what differs."""
    shapes = parameter_shapes(vocabulary, config)
    missing = [name for name in shapes if name not in weights]
    unexpected = [name for name in weights if name not in shapes]
    if missing or unexpected:
        parts = ([f"missing {', '.join(repr(n) for n in missing[:5])}"] if missing else []) + (
            [f"unexpected {', '.join(repr(n) for n in unexpected[:5])}"] if unexpected else [])
        raise ValueError("; ".join(parts))
    for name, shape in shapes.items():
        value = weights[name]
        if not isinstance(value, np.ndarray) or value.dtype != np.float32:
            raise ValueError(f"{name!r} is not a float32 array")
        if value.shape != shape:
            raise ValueError(f"{name!r} has shape {tuple(value.shape)}, the model's is {shape}")


def sigmoid(x: np.ndarray) -> np.ndarray:
    # clipped where exp would overflow float32 (σ(±80) is 0 or 1 to float32's precision)
    return np.float32(1.0) / (np.float32(1.0) + np.exp(-np.clip(x, -80.0, 80.0)))


class _Linear:
    """``x W^T + b`` with W transposed once."""

    __slots__ = ("weight", "bias")

    def __init__(self, weights: Mapping[str, np.ndarray], name: str):
        self.weight = np.ascontiguousarray(weights[f"{name}.weight"].T)
        bias = weights.get(f"{name}.bias")
        self.bias = None if bias is None else bias.copy()

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y = x @ self.weight
        return y if self.bias is None else y + self.bias


class _MLP:
    """Linear, ReLU, Linear (:func:`generator.model.mlp`)."""

    __slots__ = ("first", "second")

    def __init__(self, weights: Mapping[str, np.ndarray], name: str):
        self.first, self.second = _Linear(weights, f"{name}.0"), _Linear(weights, f"{name}.2")

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.second(np.maximum(self.first(x), np.float32(0.0)))


class _Cell:
    """The input and hidden products of a GRUCell or LSTMCell: ``(W_ih x + b_ih, W_hh h + b_hh)``."""

    __slots__ = ("ih", "hh")

    def __init__(self, weights: Mapping[str, np.ndarray], name: str):
        self.ih = (np.ascontiguousarray(weights[f"{name}.weight_ih"].T), weights[f"{name}.bias_ih"].copy())
        self.hh = (np.ascontiguousarray(weights[f"{name}.weight_hh"].T), weights[f"{name}.bias_hh"].copy())

    def gates(self, x: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return x @ self.ih[0] + self.ih[1], h @ self.hh[0] + self.hh[1]


class _GRU(_Cell):
    def __call__(self, x: np.ndarray, h: np.ndarray) -> np.ndarray:
        gi, gh = self.gates(x, h)
        H = h.shape[-1]
        r = sigmoid(gh[..., :H] + gi[..., :H])
        z = sigmoid(gh[..., H:2 * H] + gi[..., H:2 * H])
        n = np.tanh(gi[..., 2 * H:] + gh[..., 2 * H:] * r)
        return (h - n) * z + n  # torch's (1 - z) n + z h, in its order


class _LSTM(_Cell):
    def __call__(self, x: np.ndarray, state: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        h, c = state
        gi, gh = self.gates(x, h)
        gates = gh + gi
        H = h.shape[-1]
        i, f = sigmoid(gates[..., :H]), sigmoid(gates[..., H:2 * H])
        g, o = np.tanh(gates[..., 2 * H:3 * H]), sigmoid(gates[..., 3 * H:])
        c_next = f * c + i * g
        return o * np.tanh(c_next), c_next


class _PairKeys:
    """:class:`generator.model.PairKeys`: ``out(relu(source(h_u) + target(h_v))) ⊙ category(e)``."""

    __slots__ = ("source", "target", "out", "category")

    def __init__(self, weights: Mapping[str, np.ndarray], name: str):
        self.source, self.target = _Linear(weights, f"{name}.source"), _Linear(weights, f"{name}.target")
        self.out = _Linear(weights, f"{name}.out")
        self.category = weights[f"{name}.category.weight"].copy()

    def __call__(self, h_u: np.ndarray, h_v: np.ndarray, categories: np.ndarray) -> np.ndarray:
        pairs = self.out(np.maximum(self.source(h_u) + self.target(h_v), np.float32(0.0)))
        return pairs * self.category[categories]


def _scores(query: np.ndarray, keys: np.ndarray, scale: np.float32) -> np.ndarray:
    """``einsum("rsh,rkh->rsk")`` times ``scale``."""
    return np.matmul(query, np.swapaxes(keys, 1, 2)) * scale


class InferenceModel:
    """A trained generator's weights and forward pass in numpy (module docstring); sampled by
    :class:`generator.sampling.Sampler`. ``weights``: the state dict as float32 arrays (checked:
    :func:`check_weights`)."""

    def __init__(self, vocabulary: GeneratorVocabulary, config: ModelConfig, rules: Mapping[str, SpecRules] | None,
                 weights: Mapping[str, np.ndarray]):
        check_weights(weights, vocabulary, config)
        self.vocabulary = vocabulary
        self.config = config
        self.rules: dict[str, SpecRules] = dict(rules or {})
        self.weights = {name: np.array(weights[name], dtype=np.float32, copy=True)
                        for name in parameter_shapes(vocabulary, config)}  # the state dict, in its order
        w = self.weights
        self.n_node_categories, self.n_edge_categories = len(vocabulary.node_categories), vocabulary.n_edge_categories
        self.node_embedding = w["node_embedding.weight"]
        self.edge_embedding = w["edge_embedding.weight"]
        self.edge_gate, self.edge_feature = _Linear(w, "edge_gate"), _Linear(w, "edge_feature")
        self.messages = [_MLP(w, f"messages.{r}") for r in range(config.rounds)]
        self.updates = [_GRU(w, f"updates.{r}") for r in range(config.rounds)]
        self.summary_gate, self.summary_feature = _Linear(w, "summary_gate"), _Linear(w, "summary_feature")
        self.label_embedding = w["label_embedding.weight"]
        self.combine = _MLP(w, "combine")
        self.temporal = _LSTM(w, "temporal") if config.temporal else None
        self.initial_state = w["initial_state"]
        self.termination = _MLP(w, "termination")
        self.delete_node_query, self.delete_node_key = _Linear(w, "delete_node_query"), _Linear(w, "delete_node_key")
        self.delete_edge_query, self.delete_edge_keys = _Linear(w, "delete_edge_query"), _PairKeys(w,
                                                                                                   "delete_edge_keys")
        self.add_node = _MLP(w, "add_node")
        self.init_node = _MLP(w, "init_node")
        self.add_edge_query, self.add_edge_keys = _Linear(w, "add_edge_query"), _PairKeys(w, "add_edge_keys")
        self.stop_keys = w["stop_keys"]
        self.scale = np.float32(1.0 / math.sqrt(config.hidden))

    @classmethod
    def of(cls, model) -> InferenceModel:
        """``model`` for sampling: itself if it is one, a loaded checkpoint's (``.inference``), or a torch
        :class:`generator.model.GraphGenerator`'s weights as they are now (copied: training may go on)."""
        if isinstance(model, InferenceModel):
            return model
        inference = getattr(model, "inference", None)
        if isinstance(inference, InferenceModel):
            return inference
        weights = {name: value.detach().cpu().numpy() for name, value in model.state_dict().items()}
        return cls(model.vocabulary, model.config, model.rules, weights)

    def eval(self) -> InferenceModel:
        """Nothing to switch (no dropout): as torch's ``eval()``, for callers of either model."""
        return self

    # -- graphs -------------------------------------------------------------------------------------

    def node_states(self, categories: np.ndarray) -> np.ndarray:
        return self.node_embedding[categories]

    def propagate(self, h: np.ndarray, source: np.ndarray, target: np.ndarray, edge_features: np.ndarray,
                  table: np.ndarray | None = None) -> np.ndarray:
        """T rounds of Eq. 1 (:meth:`generator.model.GraphGenerator.propagate`)."""
        if source.size == 0:
            zero = np.zeros_like(h)
            for update in self.updates:
                h = update(zero, h)
            return h
        h_edge = edge_features @ (self.edge_table() if table is None else table)
        for message, update in zip(self.messages, self.updates, strict=True):
            m = message(np.concatenate([h[source], h[target], h_edge], axis=1))
            a = np.zeros_like(h)
            np.add.at(a, target, m)  # torch's index_add: in the edges' order
            h = update(a, h)
        return h

    def edge_table(self) -> np.ndarray:
        """Eq. 2 per edge category, ``(2|E|, H)``."""
        return sigmoid(self.edge_gate(self.edge_embedding)) * self.edge_feature(self.edge_embedding)

    def summarise(self, h: np.ndarray, graph: np.ndarray, n_graphs: int) -> np.ndarray:
        """``h_G`` of every graph, Eq. 4: ``(n_graphs, H)``; an empty graph's summary is zero."""
        gated = sigmoid(self.summary_gate(h)) * self.summary_feature(h)
        out = np.zeros((n_graphs, h.shape[1]), dtype=np.float32)
        np.add.at(out, graph, gated)
        return out

    # -- time ----------------------------------------------------------------------------------------

    def start(self, batch: int) -> tuple[np.ndarray, np.ndarray]:
        """(s^0, LSTM cell state) for ``batch`` sequences."""
        return (np.broadcast_to(self.initial_state[0], (batch, self.config.hidden)),
                np.broadcast_to(self.initial_state[1], (batch, self.config.hidden)))

    def step(self, summary: np.ndarray, labels: np.ndarray, state):
        """Eq. 5: (s^{k+1}, next state) from h_G^k ``(B, H)``, label indices ``(B,)`` and the state."""
        x = self.combine(np.concatenate([summary, self.label_embedding[labels]], axis=1))
        if self.temporal is None:
            return x, state
        s, cell = self.temporal(x, state)
        return (x + s if self.config.residual else s), (s, cell)

    def stop_logit(self, s: np.ndarray) -> np.ndarray:
        return self.termination(s)[..., 0]

    # -- modules (scores before masking; the last axis is [STOP, candidates...]) ------------------------

    def delete_node_keys(self, h_candidates: np.ndarray) -> np.ndarray:
        """``(R, N, H)`` candidate node states → ``(R, 1 + N, H)``: STOP's key, then the candidates'."""
        stop = np.broadcast_to(self.stop_keys[0], (h_candidates.shape[0], 1, self.config.hidden))
        return np.concatenate([stop, self.delete_node_key(h_candidates)], axis=1)

    def delete_node_scores_of(self, query: np.ndarray, keys: np.ndarray) -> np.ndarray:
        """``query (R, S, 3H)`` against :meth:`delete_node_keys` → ``(R, S, 1 + N)``."""
        return _scores(self.delete_node_query(query), keys, self.scale)

    def delete_edge_keys_of(self, h_u: np.ndarray, h_v: np.ndarray, categories: np.ndarray) -> np.ndarray:
        return self.delete_edge_keys(h_u, h_v, categories)

    def delete_edge_table(self, keys: np.ndarray) -> np.ndarray:
        """Candidate edge keys ``(R, E, H)`` → ``(R, 1 + E, H)``: STOP's key first."""
        stop = np.broadcast_to(self.stop_keys[1], (keys.shape[0], 1, self.config.hidden))
        return np.concatenate([stop, keys], axis=1)

    def delete_edge_scores_of(self, query: np.ndarray, table: np.ndarray) -> np.ndarray:
        return _scores(self.delete_edge_query(query), table, self.scale)

    def add_node_scores(self, query: np.ndarray) -> np.ndarray:
        """``(..., 3H)`` → ``(..., 1 + n_node_categories)``: STOP first."""
        logits = self.add_node(query)
        return np.concatenate([logits[..., -1:], logits[..., :-1]], axis=-1)

    def new_node_state(self, categories: np.ndarray, query: np.ndarray) -> np.ndarray:
        """f_init(x_u, h*_G), section 5.2 (3)."""
        return self.init_node(np.concatenate([self.node_embedding[categories], query], axis=-1))

    def add_edge_keys_of(self, h_u: np.ndarray, h_v: np.ndarray, categories: np.ndarray) -> np.ndarray:
        return self.add_edge_keys(h_u, h_v, categories)

    def add_edge_table(self, keys: np.ndarray) -> np.ndarray:
        """Keys of the supported candidates ``(R, K, H)`` → ``(R, 2 + K, H)``: STOP's and OTHER's first."""
        stops = np.broadcast_to(self.stop_keys[2:4], (keys.shape[0], 2, self.config.hidden))
        return np.concatenate([stops, keys], axis=1)

    def add_edge_scores_of(self, query: np.ndarray, table: np.ndarray) -> np.ndarray:
        return _scores(self.add_edge_query(query), table, self.scale)
