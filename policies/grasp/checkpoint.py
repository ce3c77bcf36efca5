"""Grasp-policy checkpoints: a `GraspCVAE` with its config, weights and training provenance."""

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
from policies.grasp.cvae import GraspCVAE

KIND = "grasp"


def default_grasp_path() -> Path:
    """The shipped grasp-policy checkpoint."""
    return default_checkpoint_path(KIND)


def save_grasp_model(
    path: str | os.PathLike[str], model: GraspCVAE, metadata: dict[str, Any] | None = None
) -> str:
    """Write `model` to `path`; returns the checkpoint version string."""
    saved = save_checkpoint(path, Checkpoint(KIND, model.config(), model.state_dict(), metadata or {}))
    return saved.version


def load_grasp_model(path: str | os.PathLike[str] | None = None) -> tuple[GraspCVAE, Checkpoint]:
    """The CVAE stored at `path` (default: the shipped one), in eval mode, and its checkpoint."""
    path = Path(path) if path is not None else default_grasp_path()
    checkpoint = load_checkpoint(path, KIND)
    try:
        model = GraspCVAE.from_config(checkpoint.config)
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{path}: grasp config {checkpoint.config!r} is invalid: {exc}") from exc
    load_weights(model, checkpoint, str(path))
    model.eval()
    return model, checkpoint
