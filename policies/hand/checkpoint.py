"""Hand-policy checkpoints: a `HandGRU` with its config (which names its robot), weights and
training provenance, through the shared `policies.checkpoints` format.

A missing, unreadable or foreign file is the shared loader's `CheckpointError` (it names the
file and ``tandem train hand``); on top of that, a checkpoint trained for another robot is
refused the same way: its joints are not this robot's.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from policies.checkpoints import (
    Checkpoint,
    default_checkpoint_path,
    load_checkpoint,
    load_weights,
    save_checkpoint,
)
from policies.errors import CheckpointError
from policies.hand.model import HandGRU

KIND = "hand"


def default_hand_path() -> Path:
    """The shipped hand-policy checkpoint (``policies/checkpoints/hand.pt``)."""
    return default_checkpoint_path(KIND)


def save_hand_policy(path: str | os.PathLike[str], model: HandGRU,
                     metadata: dict[str, Any] | None = None) -> str:
    """Write `model` to `path`; returns the checkpoint version string."""
    saved = save_checkpoint(path, Checkpoint(KIND, model.config(), model.state_dict(),
                                             metadata or {}))
    return saved.version


def load_hand_policy(path: str | os.PathLike[str] | None = None, robot: str = "xarm7_ability"
                     ) -> tuple[HandGRU, Checkpoint]:
    """The hand policy for `robot` stored at `path` (default: the shipped one), in eval mode."""
    path = Path(path) if path is not None else default_hand_path()
    checkpoint = load_checkpoint(path, KIND)
    trained_for = checkpoint.config.get("robot")
    if trained_for != robot:
        raise CheckpointError(
            f"{path} holds a hand policy for robot {trained_for!r}, not {robot!r}; produce one "
            f"with `tandem train hand --robot {robot} --out {path}`")
    try:
        model = HandGRU.from_config(checkpoint.config)
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(
            f"{path}: hand policy config {checkpoint.config!r} is invalid: {exc}; re-create it "
            f"with `tandem train hand`") from exc
    load_weights(model, checkpoint, str(path))
    model.eval()
    return model, checkpoint
