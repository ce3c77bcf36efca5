"""Grasp-policy checkpoints: a `GraspCVAE` (and its `GraspScorer`, when trained) with their
configs, weights and training provenance, in one file.

The CVAE's config and weights sit at the top level, as in files written before the scorer
existed (those still load, without a scorer); the scorer's config is under ``config["scorer"]``
and its weights under ``scorer.``-prefixed keys.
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
from policies.grasp.cvae import GraspCVAE
from policies.grasp.scorer import GraspScorer

KIND = "grasp"
_SCORER_PREFIX = "scorer."


def default_grasp_path() -> Path:
    """The shipped grasp-policy checkpoint."""
    return default_checkpoint_path(KIND)


def save_grasp_model(
    path: str | os.PathLike[str], model: GraspCVAE, metadata: dict[str, Any] | None = None,
    scorer: GraspScorer | None = None,
) -> str:
    """Write `model` (and `scorer`) to `path`; returns the checkpoint version string."""
    config: dict[str, Any] = dict(model.config())
    state = dict(model.state_dict())
    if scorer is not None:
        config["scorer"] = scorer.config()
        state.update({_SCORER_PREFIX + k: v for k, v in scorer.state_dict().items()})
    saved = save_checkpoint(path, Checkpoint(KIND, config, state, metadata or {}))
    return saved.version


def load_grasp_models(
    path: str | os.PathLike[str] | None = None,
) -> tuple[GraspCVAE, GraspScorer | None, Checkpoint]:
    """The CVAE and scorer (None if the file has none) stored at `path` (default: the shipped
    one), in eval mode, and the checkpoint."""
    path = Path(path) if path is not None else default_grasp_path()
    checkpoint = load_checkpoint(path, KIND)
    state = checkpoint.state_dict
    cvae_state = {k: v for k, v in state.items() if not k.startswith(_SCORER_PREFIX)}
    scorer_state = {
        k[len(_SCORER_PREFIX):]: v for k, v in state.items() if k.startswith(_SCORER_PREFIX)
    }
    try:
        model = GraspCVAE.from_config(checkpoint.config)
        scorer_config = checkpoint.config.get("scorer")
        scorer = GraspScorer.from_config(scorer_config) if scorer_config is not None else None
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(
            f"{path}: grasp config {checkpoint.config!r} is invalid: {exc}") from exc
    load_weights(model, Checkpoint(KIND, checkpoint.config, cvae_state), str(path))
    model.eval()
    if scorer is not None:
        load_weights(scorer, Checkpoint(KIND, checkpoint.config, scorer_state), str(path))
        scorer.eval()
    elif scorer_state:
        raise CheckpointError(f"{path} holds scorer weights but no scorer config")
    return model, scorer, checkpoint


def load_grasp_model(path: str | os.PathLike[str] | None = None) -> tuple[GraspCVAE, Checkpoint]:
    """The CVAE stored at `path` (default: the shipped one), in eval mode, and its checkpoint."""
    model, _, checkpoint = load_grasp_models(path)
    return model, checkpoint
