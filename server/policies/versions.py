"""Registering a trained checkpoint: object store upload + a row in the policy index.

Keys are content-addressed (``policies/<kind>/<sha256 prefix>.pt``): registering the same bytes
twice uploads nothing new, and a cached copy named by its key never goes stale.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from storage.db import Database, get_latest_policy_version, register_policy_version
from storage.db.releases import get_release, promote_version, record_refusal
from storage.objectstore import ObjectStore

SHIPPED = "shipped"
"""The version name of the checkpoints that ship in ``policies/checkpoints/`` (version 0)."""

KEY_PREFIX = "policies"
_HASH_CHARS = 16


_SHIPPED_HASH_CHARS = 8


def shipped_label(kind: str, path: Path | None = None) -> str:
    """What a session running the shipped checkpoint records: ``kind@shipped+<sha256[:8]>`` of
    the file at `path` (``kind@shipped`` without one, or when the file is missing). The digest
    is what tells two recordings apart when a release replaced the shipped file in between."""
    label = f"{kind}@{SHIPPED}"
    if path is None or not Path(path).is_file():
        return label
    return f"{label}+{_file_digest(path)[:_SHIPPED_HASH_CHARS]}"


def checkpoint_key(kind: str, path: Path) -> str:
    """The object key of the checkpoint file at `path`: ``policies/<kind>/<sha256[:16]>.pt``."""
    return f"{KEY_PREFIX}/{kind}/{_file_digest(path)[:_HASH_CHARS]}.pt"


def _file_digest(path: Path) -> str:
    """Hex SHA-256 of the file's bytes: the one content identity of a checkpoint file."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@dataclass(frozen=True)
class RegisteredPolicy:
    """What `register_checkpoint` did: the new version's label, id, key and parent label, and
    whether it was promoted (what new episodes run)."""

    label: str
    version_id: str
    checkpoint_key: str
    parent: str | None
    promoted: bool = False


def register_checkpoint(database: Database, store: ObjectStore, kind: str, path: Path,
                        metrics: dict[str, Any] | None = None, *, promote: bool = False,
                        actor: str | None = None) -> RegisteredPolicy:
    """Upload the checkpoint at `path` and register it as the next version of `kind`.

    Its parent is the latest version registered before it (the lineage of retraining rounds);
    `metrics` (the evaluation of the training run) are stored on the version row. Registered
    is not yet run: sessions run a kind's *promoted* version (`storage.db.releases`), which
    the retraining gate moves (`server.retraining.gate`). `promote` makes it the promoted
    version at once (a person's `tandem train`), unless the kind is pinned: then the refusal
    is recorded and the version stays registered only."""
    key = checkpoint_key(kind, path)
    if not store.exists(key):
        store.put_file(key, path)
    with database.transaction() as tx:
        parent = get_latest_policy_version(tx, kind)
        row = register_policy_version(tx, kind=kind, checkpoint_key=key, metrics=metrics,
                                      parent_id=None if parent is None else parent.id)
        promoted = False
        if promote:
            if get_release(tx, kind, for_update=True).pinned:
                record_refusal(tx, kind, row.id, actor=actor,
                               reason=f"{kind} is pinned; registered without promoting")
            else:
                promote_version(tx, kind, row.id, actor=actor, reason="registered by hand")
                promoted = True
        return RegisteredPolicy(row.label, str(row.id), key,
                                None if parent is None else parent.label, promoted)


def switcher_gate_refusal(evaluation: dict[str, Any], max_frame_error: float) -> str | None:
    """Why a switcher with held-out `evaluation` (`SwitcherEvaluation.as_dict`) must not be
    registered under the `max_frame_error` gate (held-out abs frame error, frames at 20 Hz;
    `tandem train switcher` defaults it to Neural Teleop's default model,
    `policies.switcher.evaluation.SEED_TABLE_III`); None when it passes. Registration is what
    sessions pick up, so a retraining on bad or too few corrections must not reach them."""
    error = evaluation.get("abs_frame_error")
    episodes = evaluation.get("n_episodes", 0)
    if not episodes or error is None or not math.isfinite(float(error)):
        return "no held-out episodes to judge it on"
    if float(error) > max_frame_error:
        return (f"held-out abs frame error {float(error):.2f} frames is above the gate of "
                f"{max_frame_error:.2f} frames")
    return None
