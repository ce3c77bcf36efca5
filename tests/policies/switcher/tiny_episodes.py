"""Tiny labelled episodes built in numpy, for training and evaluation tests that must run in
seconds: the operator's joint 0 sweeps towards the object, and the switch happens when it
reaches a value set by where the object is (so the network has to combine cloud and joints)."""

from __future__ import annotations

import numpy as np

from policies.switcher.dataset import SwitcherEpisode


def tiny_episodes(
    n: int, seed: int = 0, frames: int = 60, points: int = 32
) -> list[SwitcherEpisode]:
    rng = np.random.default_rng(seed)
    episodes = []
    for i in range(n):
        target_x = rng.uniform(0.35, 0.55)
        cloud = rng.normal([target_x, 0.0, 0.05], 0.015, (frames, points, 3)).astype(np.float32)
        speed = rng.uniform(0.015, 0.025)
        q = np.zeros((frames, 13))
        q[:, 0] = 0.1 + speed * np.arange(frames)
        switch = int(np.clip(np.searchsorted(q[:, 0], target_x + 0.2), 0, frames - 1))
        pose = np.tile([0.3, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0], (frames, 1))
        episodes.append(SwitcherEpisode(f"tiny-{seed}-{i}", cloud, q, pose, switch, 0.05, "tiny"))
    return episodes
