"""The generator's sizes (:class:`ModelConfig`) and the bounds a checkpoint is held to: plain data, no torch.

:mod:`generator.model` (torch, training) and :mod:`generator.inference` (numpy, sampling) both build from these.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

MAX_HIDDEN = 1024  # app.cli's --hidden bound; the shipped models have 64
MAX_ROUNDS = 16  # app.cli's --rounds bound; the shipped models have 3
MAX_VOCABULARY = 10_000  # categories, interactions, statuses or labels a checkpoint may name


@dataclass(frozen=True)
class ModelConfig:
    """Sizes of the model. ``hidden`` is every state's width (node, summary, temporal, keys)."""

    hidden: int = 64
    rounds: int = 3  # T, section 5.5
    temporal: bool = True  # False: the ablation without the temporal module (Eq. 5)
    residual: bool = True  # the temporal signal adds to f_t's output (see the module docstring)

    def __post_init__(self):
        # a checkpoint's config is the file's word: checked before any tensor is made (rounds = 10**9 or
        # hidden = 100000 would take the memory of the machine)
        for name, value, highest in (("hidden", self.hidden, MAX_HIDDEN), ("rounds", self.rounds, MAX_ROUNDS)):
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= highest:
                raise ValueError(f"{name} must be a whole number 1 to {highest}, got {str(value)[:40]}")
        for name in ("temporal", "residual"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {str(getattr(self, name))[:40]}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> ModelConfig:
        # checkpoints written before ``residual`` existed were trained without it
        return cls(**{"residual": False, **data})
