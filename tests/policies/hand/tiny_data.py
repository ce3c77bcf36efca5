"""Tiny hand sequences built in numpy, for training tests that must run in seconds: fingers
close at eq. 1's rate until they meet an object at a random angle, then the contact force
builds and the commanded increment decays."""

from __future__ import annotations

import numpy as np

from policies.hand.dataset import HandDataset, HandSequence
from policies.hand.features import feature_vector
from tests.policies.hand.sensing import HAND, N_EFFORTS

C, K = 0.1, 0.05


def tiny_sequence(rng: np.random.Generator, name: str, source: str, steps: int = 30
                  ) -> HandSequence:
    contact = rng.uniform(0.6, 1.4)
    q = np.full(6, 0.3)
    q[0] = -1.8
    features, deltas = [], []
    closing = list(HAND.closing_indices)  # per fingertip, its closing joint
    for _ in range(steps):
        tips = np.where(q[closing] > contact, 400.0 * (q[closing] - contact), 0.0)
        delta = np.zeros(6)
        delta[closing] = C * np.exp(-K * tips)
        features.append(feature_vector(q, np.zeros(N_EFFORTS), tips))
        deltas.append(delta)
        q = q + 0.4 * delta
    return HandSequence(name, source, "tiny", np.stack(features), np.stack(deltas))


def tiny_dataset(n: int = 24, seed: int = 0) -> HandDataset:
    rng = np.random.default_rng(seed)
    sources = ("force-controller", "operator")
    return HandDataset([tiny_sequence(rng, f"tiny-{i}", sources[i % 2]) for i in range(n)],
                       {"source": "tiny"})
