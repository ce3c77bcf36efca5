"""The uncertainty detector's threshold from an intervention budget (ThriftyDAgger, Sec. IV-B).

ThriftyDAgger picks the novelty threshold so that, on held-out data, the robot would have asked
for help on a chosen fraction of its steps: the ``(1 - budget)`` quantile of the policy's
per-step uncertainty over held-out rollouts. `threshold_for_budget` is that quantile;
`rollout_uncertainties` runs the policy on its own on held-out seeds (nobody takes over, so the
figure is the policy's own distribution of states) and collects them. A threshold so chosen is
given to a session through `AutonomyConfig.uncertainty_threshold`, or stored with the checkpoint
(metadata ``uncertainty_threshold``, which the mode reads when the session names none).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from policies.task.policy import TaskPolicy
    from sim.workcell import Workcell


def threshold_for_budget(uncertainties: Iterable[float], budget: float) -> float:
    """The threshold above which exactly `budget` (0 < budget < 1) of these steps lie."""
    values = np.asarray([u for u in uncertainties if np.isfinite(u)], dtype=np.float64)
    if values.size == 0:
        raise ValueError("no finite uncertainties to choose a threshold from")
    if not 0.0 < budget < 1.0:
        raise ValueError(f"an intervention budget is a fraction of steps in (0, 1), not {budget}")
    return float(np.quantile(values, 1.0 - budget))


def _look(workcell: Workcell) -> np.ndarray | None:
    from sim.pointcloud import PointCloudError

    try:
        return workcell.object_points(64)
    except PointCloudError:  # hidden this step: the policy uses the last cloud it saw
        return None


def rollout_uncertainties(workcell: Workcell, policy: TaskPolicy, seeds: Sequence[int],
                          max_steps: int) -> list[float]:
    """The policy's uncertainty on every step of autonomous rollouts on `seeds`."""
    found: list[float] = []
    for seed in seeds:
        obs = workcell.reset(seed)
        policy.reset()
        for _ in range(max_steps):
            points = _look(workcell) if policy.ensemble.spec.uses_points else None
            proposal = policy.act(obs, points)
            found.append(proposal.uncertainty)
            if policy.validate(proposal.action) is not None:
                break
            obs = workcell.step(proposal.action)
            if obs.success or obs.failure is not None:
                break
    return found


def store_threshold(path: str | os.PathLike[str], out: str | os.PathLike[str],
                    threshold: float, budget: float, seeds: Sequence[int]) -> str:
    """Write the task checkpoint at `path` to `out` with `threshold` in its metadata
    (``uncertainty_threshold``, and how it was chosen: ``uncertainty_budget``,
    ``uncertainty_seeds``); the new file's version. Weights and config are unchanged."""
    from dataclasses import replace

    from policies.checkpoints import load_checkpoint, save_checkpoint

    checkpoint = load_checkpoint(path, "task")
    metadata = {**checkpoint.metadata, "uncertainty_threshold": float(threshold),
                "uncertainty_budget": float(budget), "uncertainty_seeds": list(seeds)}
    return save_checkpoint(out, replace(checkpoint, metadata=metadata)).version
