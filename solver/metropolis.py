"""The Metropolis–Hastings step of the annealer (section 6.2, Eq. 8 and Eq. 9), as one object.

At temperature ``t`` a state Γ of cost C(Γ) has the Boltzmann-like objective f(Γ) = exp(-C(Γ)/t)
(Eq. 8), and a proposed state Γ' is accepted with probability

    α(Γ'|Γ) = min(f(Γ') / f(Γ), 1) = min(exp((C(Γ) - C(Γ')) / t), 1)        (Eq. 9)

:class:`Metropolis` holds ``t`` (the annealer lowers it, :meth:`Metropolis.cool`) and decides for a
whole batch of chains at once. When each chain draws several candidate moves, :meth:`Metropolis.choose`
picks one of them by its Eq. 8 weight before :meth:`Metropolis.accept` decides on it (a multiple-try
proposal). In the spirit of ``scipy.optimize``'s ``Metropolis`` test in basin-hopping.
"""

from __future__ import annotations

import numpy as np


class Metropolis:
    """Eq. 8-9 at temperature ``t``, vectorised over chains; the random numbers come from the caller's
    ``numpy.random.Generator``, one ``rng.random`` draw per chain for :meth:`accept` and one
    ``rng.gumbel`` draw per candidate for :meth:`choose`, so the same seed gives the same decisions.

    >>> m = Metropolis(0.5)
    >>> m.probability(np.array([1.0, 1.0]), np.array([0.5, 1.5])).round(6)  # an improvement, a worse state
    array([1.      , 0.367879])
    >>> m.accept(np.array([1.0]), np.array([0.2]), np.random.default_rng(0))  # improvements: always
    array([ True])
    >>> m.weights(np.array([[0.0, 0.5]])).round(6)  # Eq. 8 weights, normalised per chain
    array([[0.731059, 0.268941]])
    """

    def __init__(self, t: float):
        self.t = t

    def cool(self, decay: float) -> None:
        """One step of the geometric schedule: ``t <- t * decay``."""
        self.t *= decay

    def probability(self, C: np.ndarray, C_new: np.ndarray) -> np.ndarray:
        """Eq. 9: ``min(exp((C - C') / t), 1)`` per chain (the exponent is clipped at 0 before the exp:
        the same value, without overflow)."""
        return np.exp(np.minimum((C - C_new) / self.t, 0.0))

    def accept(self, C: np.ndarray, C_new: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Which chains move from cost ``C`` to their proposal's cost ``C_new``: ``(chains,)`` bool, from
        ``rng.random(chains)`` (drawn whatever the costs are). An improvement (or an equal cost, t > 0)
        is always accepted, a worse state with probability exp(-ΔC/t)."""
        return rng.random(len(C_new)) < self.probability(C, C_new)

    def weights(self, C_candidates: np.ndarray) -> np.ndarray:
        """Eq. 8 weights f = exp(-C/t) of each chain's candidates ``(chains, tries)``, normalised per chain
        (softmax(-C/t)): the probabilities with which :meth:`choose` picks them."""
        z = -(C_candidates - C_candidates.min(axis=1, keepdims=True)) / self.t
        f = np.exp(z)
        return f / f.sum(axis=1, keepdims=True)

    def choose(self, C_candidates: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Per chain, the index of one of its candidates ``(chains, tries)``, drawn with probability
        :meth:`weights` (Gumbel-max: the argmax of -C/t plus standard Gumbel noise, one draw per
        candidate, ``rng.gumbel(size=(chains, tries))``; -C/t is shifted by the smallest candidate
        cost of all chains, which changes no probability and keeps the scores finite)."""
        score = (C_candidates.min() - C_candidates) / self.t + rng.gumbel(size=C_candidates.shape)
        return np.argmax(score, axis=1)
