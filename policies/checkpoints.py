"""Saving and loading trained policies, with errors that tell the user what to do.

A checkpoint is one `torch.save` file holding plain data only (tensors, numbers, strings, lists,
dicts), so it loads with ``weights_only=True`` and never executes code from the file. Its
*version* is the kind plus a hash of the file's bytes: two files with the same weights get the
same version, and the recorder can stamp every step with the exact model that produced it.
"""

from __future__ import annotations

import hashlib
import io
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from policies.errors import CheckpointError

FORMAT = "tandem-policy-checkpoint"
FORMAT_VERSION = 1
CHECKPOINT_DIR: Path = Path(__file__).resolve().parent / "checkpoints"


@dataclass(frozen=True)
class Checkpoint:
    """What a checkpoint file holds: model kind, constructor config, weights and provenance."""

    kind: str  # "switcher" or "grasp"
    config: dict[str, Any]  # enough to rebuild the model before loading `state_dict`
    state_dict: dict[str, torch.Tensor]
    metadata: dict[str, Any] = field(default_factory=dict)  # training data, metrics, timings
    version: str = ""  # "<kind>-<first 12 hex of sha256(file)>", filled in on save/load


def default_checkpoint_path(kind: str) -> Path:
    """Where the shipped checkpoint of `kind` lives (``policies/checkpoints/<kind>.pt``)."""
    return CHECKPOINT_DIR / f"{kind}.pt"


def _version(kind: str, data: bytes) -> str:
    return f"{kind}-{hashlib.sha256(data).hexdigest()[:12]}"


def _plain(value: Any) -> Any:
    """`value` with numpy scalars/arrays and tuples turned into Python numbers and lists, so the
    file loads with ``weights_only=True`` (which refuses numpy objects)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def save_checkpoint(path: str | os.PathLike[str], checkpoint: Checkpoint) -> Checkpoint:
    """Write `checkpoint` atomically to `path`; returns it with its version filled in."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "kind": checkpoint.kind,
        "config": _plain(checkpoint.config),
        "state_dict": {k: v.detach().cpu().contiguous() for k, v in checkpoint.state_dict.items()},
        "metadata": _plain(checkpoint.metadata),
    }
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save(payload, tmp)
    data = tmp.read_bytes()
    os.replace(tmp, path)  # a crash mid-write never leaves a truncated checkpoint behind
    return Checkpoint(
        checkpoint.kind, checkpoint.config, payload["state_dict"], checkpoint.metadata,
        _version(checkpoint.kind, data),
    )


def load_checkpoint(path: str | os.PathLike[str], kind: str) -> Checkpoint:
    """Read a checkpoint of `kind` from `path`.

    Raises `CheckpointError` when the file is missing, is not a Tandem checkpoint, is corrupt,
    or holds another kind of model.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(
            f"no {kind} checkpoint at {path}; produce one with `tandem train {kind}`"
        )
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise CheckpointError(f"cannot read {kind} checkpoint {path}: {exc}") from exc
    try:
        payload = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a damaged file (pickle, zip, EOF)
        raise CheckpointError(
            f"{path} is not a readable checkpoint (corrupt or truncated?): {exc}; "
            f"re-create it with `tandem train {kind}`"
        ) from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a Tandem policy checkpoint")
    if payload.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(
            f"{path} has checkpoint format {payload.get('format_version')!r}; this Tandem reads "
            f"format {FORMAT_VERSION}; re-create it with `tandem train {kind}`"
        )
    if payload.get("kind") != kind:
        raise CheckpointError(f"{path} holds a {payload.get('kind')!r} model, not a {kind!r} one")
    state = payload.get("state_dict")
    config = payload.get("config")
    if not isinstance(state, dict) or not isinstance(config, dict):
        raise CheckpointError(f"{path} lacks its weights or model config")
    return Checkpoint(kind, config, state, payload.get("metadata") or {}, _version(kind, data))


def load_weights(module: torch.nn.Module, checkpoint: Checkpoint, source: str) -> None:
    """Load `checkpoint.state_dict` into `module`, turning shape/key mismatches into
    `CheckpointError` (a checkpoint from another model configuration)."""
    try:
        module.load_state_dict(checkpoint.state_dict, strict=True)
    except (RuntimeError, KeyError) as exc:
        raise CheckpointError(
            f"{source} does not fit this {checkpoint.kind} model (trained with another "
            f"configuration?): {exc}"
        ) from exc
