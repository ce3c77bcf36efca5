"""Switcher checkpoints: a `SwitcherNet` with its config, weights and training provenance."""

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
from policies.switcher.model import SwitcherNet

KIND = "switcher"


def default_switcher_path() -> Path:
    """The shipped switcher checkpoint."""
    return default_checkpoint_path(KIND)


def save_switcher(
    path: str | os.PathLike[str], model: SwitcherNet, metadata: dict[str, Any] | None = None
) -> str:
    """Write `model` to `path`; returns the checkpoint version string."""
    checkpoint = Checkpoint(KIND, model.config(), model.state_dict(), metadata or {})
    saved = save_checkpoint(path, checkpoint)
    return saved.version


def load_switcher(path: str | os.PathLike[str] | None = None) -> tuple[SwitcherNet, Checkpoint]:
    """The switcher stored at `path` (default: the shipped one), in eval mode, and its
    checkpoint."""
    path = Path(path) if path is not None else default_switcher_path()
    checkpoint = load_checkpoint(path, KIND)
    try:
        model = SwitcherNet.from_config(checkpoint.config)
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(
            f"{path}: switcher config {checkpoint.config!r} is invalid: {exc}") from exc
    load_weights(model, checkpoint, str(path))
    model.eval()
    return model, checkpoint
