"""Executing action chunks: temporal ensembling (Zhao et al., ACT, RSS 2023).

A policy with ``chunk`` > 1 predicts, every step, its targets for this step and the next
chunk - 1. Executing each chunk open-loop would react to the scene only every ``chunk`` steps;
predicting anew each step and executing only the first action throws the plan away. Temporal
ensembling does both: every step a fresh chunk is predicted, and the action executed at step t
is the weighted mean of what every chunk still covering t proposed for it, with weights
``w_i = exp(-m * i)`` where i = 0 is the oldest plan (ACT's convention, ``m`` = `DECAY`). Plans
agree on the near future, so the mean smooths a demonstrator's jitter away and commits the
policy to a motion, where a one-step policy hesitates between the modes of its demonstrators.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from policies.errors import PolicyInputError

DECAY = 0.01
"""ACT's m: small, so chunks count almost alike (a larger m holds on to old plans longer)."""


class TemporalEnsemble:
    """The plans of the last ``chunk`` steps and the action they agree on for the current one."""

    def __init__(self, chunk: int, decay: float = DECAY) -> None:
        self.chunk = int(chunk)
        self.decay = float(decay)
        self._plans: deque[np.ndarray] = deque(maxlen=self.chunk)  # newest last; (chunk, A)

    def reset(self) -> None:
        """Forget every plan (a new episode, or control came back from someone else)."""
        self._plans.clear()

    def step(self, plan: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Add this step's plan (chunk, ...) of absolute targets; what every kept plan proposes
        for this step (oldest first) and the weights to average them with."""
        plan = np.asarray(plan, dtype=np.float64)
        if len(plan) != self.chunk:
            raise PolicyInputError(f"a plan has {self.chunk} steps, got {len(plan)}")
        self._plans.append(plan)
        n = len(self._plans)
        # The i-th oldest plan was made n-1-i steps ago: its row n-1-i is for this step.
        rows = np.stack([p[n - 1 - i] for i, p in enumerate(self._plans)])
        return rows, np.exp(-self.decay * np.arange(n))
