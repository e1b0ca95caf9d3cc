"""What every sequence model of keyframe descriptions offers: scoring transitions and sampling sequences.

The torch generator (section 5) and the baselines (:mod:`generator.baselines`) implement
:class:`SequenceModel`; :mod:`generator.evaluate` sees nothing else of them.

The probability model behind :meth:`SequenceModel.transition_nll` is the one over decision streams of
section 5.2: a sequence G_1..G_K is generated from the empty graph G_0 one transition at a time; before
each transition the termination decision says "continue", and after the last one it says "stop"
(section 5.3's f_termin); a transition G_k -> G_{k+1} is the four modules in order (delete nodes, delete
edges, add nodes, add edges, :mod:`generator.transitions`), each repeating its decision until its STOP.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

from snippet.model import KeyframeDescription


@runtime_checkable
class SequenceModel(Protocol):
    """A generative model of keyframe description sequences conditioned on an activity label."""

    labels: tuple[str, ...]  # the activity labels it knows

    def transition_nll(self, keyframes: Sequence[KeyframeDescription], label: str, rng) -> list[float]:
        """The negative log-likelihood, in nats, of each transition G_k -> G_{k+1}, k = 0..K-1, G_0 empty.

        One random valid decision order per transition, drawn with
        ``generator.transitions.decision_sequence(g_k, g_next, rng)``; every module's STOP decision is scored;
        the termination decision "continue" before each transition and "stop" after the last are included
        (the final stop folded into the last transition). ``math.inf`` where the model gives the observed
        decisions probability zero.
        """
        ...

    def sample(self, label: str, rng, temperature: float = 1.0, max_keyframes: int = 20,
               init: KeyframeDescription | None = None) -> list[KeyframeDescription]:
        """A sequence G_1..G_T for ``label`` (T <= ``max_keyframes``), G_0 = ``init`` or the empty graph.

        ``rng``: a seed or a ``numpy.random.Generator``. Nodes and edges of ``init`` marked ``fixed`` are
        never deleted (sections 7.3, 7.4).
        """
        ...
