"""Short terminated samples of a test model, for comparing the sampler with teacher forcing."""

from __future__ import annotations

from collections.abc import Iterator

import torch

from generator import sampling


def short_samples(model, label: str, monkeypatch, seeds: int = 30, max_keyframes: int = 4) -> Iterator:
    """The samples of ``model`` for ``label`` over ``seeds`` seeds that terminated on their own and made at least
    one decision, drawn alone (no sampling rule) with the model nudged to stop often enough for short samples
    (its add-node STOP bias and stop keys; restored after) and the sampler's step and node caps lifted."""
    monkeypatch.setattr(sampling, "MAX_STEPS", 10_000)
    monkeypatch.setattr(sampling, "MAX_NODES", 10_000)
    with torch.no_grad():
        model.add_node[2].bias[-1] += 2.5
        model.stop_keys[2] *= 4
    try:
        for seed in range(seeds):
            result = sampling.generate(model, label, rng=seed, max_keyframes=max_keyframes, restrict=False)
            if result.stopped == "terminated" and any(result.decisions):
                yield result
    finally:
        with torch.no_grad():
            model.add_node[2].bias[-1] -= 2.5
            model.stop_keys[2] /= 4
