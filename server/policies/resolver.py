"""Which checkpoint of each policy a session runs: resolved at session creation, and again
before each episode (`server.sessions.policy_refresh`).

A kind's *promoted* version wins (`storage.db.releases`: what the retraining gate promoted, or
a person pinned or rolled back to; registering alone is not enough, so a version that was never
gated is never loaded); with none promoted the shipped checkpoint is used and labelled
``kind@shipped+<file digest>``. A registered version is fetched from the object
store into a local cache named by its object key (keys are immutable, so a cached file is never
re-fetched) and loaded once to check it is a readable checkpoint of that kind.

A promoted version that is missing from the store or unreadable refuses the session
(`PolicyUnavailable`, HTTP 503) with the label named, rather than falling back to an older
version: the operator asked for "the current policy", and quietly collecting data with another
one hides a broken release until someone reads the logs. The fix is to promote a good version
(`tandem train <kind>` promotes what it registers; `tandem policies rollback`).

A running session learns of a newly promoted version from the server, which re-resolves its
policies between episodes and hands the worker the new file; the worker loads it beside the
loop and swaps it in at its next episode's start, never mid-episode.
"""

from __future__ import annotations

import os
import threading
import uuid
from dataclasses import dataclass
from pathlib import Path

from policies.checkpoints import CHECKPOINT_DIR, load_checkpoint
from policies.errors import CheckpointError
from server.arbiter import ASSISTED_MODES, HAND_POLICY_MODES, TASK_POLICY_MODES
from server.policies.versions import shipped_label
from server.worker.assist.loading import PolicyUnavailable
from server.worker.autonomy.loading import task_kind
from server.worker.copilot.loading import HAND_KIND, LEARNED
from storage.db import Database
from storage.db.releases import promoted_version
from storage.errors import StorageError
from storage.objectstore import ObjectStore

GRASP = "grasp"
SWITCHER = "switcher"
HAND = HAND_KIND
TASK_PREFIX = task_kind("")


def _train_hint(kind: str) -> str:
    """The command that makes a checkpoint of `kind`."""
    if kind.startswith(TASK_PREFIX):
        return f"`tandem train policy --task {kind.removeprefix(TASK_PREFIX)}`"
    return f"`tandem train {kind}`"


@dataclass(frozen=True)
class ResolvedPolicy:
    """One policy of a session: its kind, the label its steps record, the local file."""

    kind: str
    label: str
    path: Path


@dataclass(frozen=True)
class SessionPolicies:
    """The policies a session runs (None: the mode does not use that policy)."""

    grasp: ResolvedPolicy | None = None
    switcher: ResolvedPolicy | None = None
    hand: ResolvedPolicy | None = None
    task: ResolvedPolicy | None = None


def _required(mode: str, hand_policy: str, task: str | None) -> dict[str, bool]:
    """Kinds `mode` loads -> whether it cannot run without it. assist-manual records the
    switcher's probability as a label when a switcher exists, but never needs it; copilot
    needs a hand checkpoint only for the learned hand policy (the force controller is its
    constants); autonomy needs its task's task policy (kind ``task_<task>``), and runs the
    grasp policy for corrections that ask for it when there is one."""
    if mode in TASK_POLICY_MODES:
        if task is None:
            raise PolicyUnavailable(f"mode {mode!r} needs the session's task to find its "
                                    "task policy")
        return {task_kind(task): True, GRASP: False}
    if mode in HAND_POLICY_MODES:
        return {HAND: True} if hand_policy == LEARNED else {}
    if mode not in ASSISTED_MODES:
        return {}
    return {GRASP: True, SWITCHER: mode == "assist-neural"}


class PolicyResolver:
    """Resolves policy versions for new sessions. Blocking (DB, store, disk): call it from a
    thread in async code."""

    def __init__(self, database: Database, store: ObjectStore, cache_dir: Path,
                 shipped_dir: Path = CHECKPOINT_DIR) -> None:
        self.database = database
        self.store = store
        self.cache_dir = Path(cache_dir)
        self.shipped_dir = Path(shipped_dir)
        # (path, size, mtime, robot) known readable
        self._checked: set[tuple[str, int, int, str | None]] = set()
        self._lock = threading.Lock()

    def for_mode(self, mode: str, *, robot: str | None = None, hand_policy: str = LEARNED,
                 task: str | None = None) -> SessionPolicies:
        """The policies a new session in `mode` runs; raises `PolicyUnavailable`. `robot`:
        the session's, which a hand or task checkpoint must have been trained for (None: not
        checked); `hand_policy`: copilot's (`server.worker.copilot.loading`); `task`: the
        session's, whose task policy autonomy runs."""
        resolved = {kind: self.resolve(kind, mode, required=required, robot=robot)
                    for kind, required in _required(mode, hand_policy, task).items()}
        return SessionPolicies(grasp=resolved.get(GRASP), switcher=resolved.get(SWITCHER),
                               hand=resolved.get(HAND),
                               task=resolved.get(task_kind(task)) if task else None)

    def resolve(self, kind: str, mode: str, *, required: bool = True,
                robot: str | None = None) -> ResolvedPolicy | None:
        """The promoted version of `kind` (else the shipped one); None only when nothing of
        `kind` exists and it is not `required`."""
        try:
            with self.database.read() as tx:
                current = promoted_version(tx, kind)
                found = None if current is None else (current.label, current.checkpoint_key)
        except StorageError as exc:
            raise PolicyUnavailable(f"mode {mode!r}: cannot read the policy index: {exc}") from exc
        if found is None:
            return self._shipped(kind, mode, required, robot)
        label, key = found
        path = self._fetch(kind, mode, label, key)
        self._check_readable(kind, mode, label, path, fetched=True, robot=robot)
        return ResolvedPolicy(kind, label, path)

    # ------------------------------------------------------------------ internals

    def _shipped(self, kind: str, mode: str, required: bool, robot: str | None
                 ) -> ResolvedPolicy | None:
        path = self.shipped_dir / f"{kind}.pt"
        label = shipped_label(kind, path)
        if not path.is_file():
            if not required:
                return None
            raise PolicyUnavailable(
                f"mode {mode!r} needs a {kind} policy: none is promoted and the shipped "
                f"{kind} checkpoint {path} does not exist; produce one with {_train_hint(kind)}")
        self._check_readable(kind, mode, label, path, fetched=False, robot=robot)
        return ResolvedPolicy(kind, label, path)

    def _fetch(self, kind: str, mode: str, label: str, key: str) -> Path:
        local = self.cache_dir / key
        if local.is_file():
            return local
        local.parent.mkdir(parents=True, exist_ok=True)
        # Fetched under a unique name and renamed: a concurrent session creation fetching the
        # same key, or a crash mid-copy, never leaves a half-written file under the key.
        partial = local.with_name(f".{local.name}.{uuid.uuid4().hex}.part")
        try:
            self.store.get_file(key, partial)
            os.replace(partial, local)
        except StorageError as exc:
            partial.unlink(missing_ok=True)
            raise PolicyUnavailable(
                f"mode {mode!r}: {label}, the promoted {kind} policy, cannot be "
                f"fetched from the object store (key {key}): {exc}; register a good version "
                f"with {_train_hint(kind)}") from exc
        return local

    def _check_readable(self, kind: str, mode: str, label: str, path: Path, *,
                        fetched: bool, robot: str | None = None) -> None:
        stat = path.stat()
        fingerprint = (str(path), stat.st_size, stat.st_mtime_ns, robot)
        with self._lock:
            if fingerprint in self._checked:
                return
        try:
            if kind.startswith(TASK_PREFIX) and robot is not None:
                # ... and a task checkpoint for another task or robot, or whose inputs do not
                # fit this robot (its message names the file and `tandem train policy`).
                from policies.task.checkpoint import load_task_policy

                load_task_policy(path, kind.removeprefix(TASK_PREFIX), robot)
            elif kind == HAND and robot is not None:
                # A hand checkpoint is also refused for another robot's hand (its joints).
                from policies.hand.checkpoint import load_hand_policy

                load_hand_policy(path, robot)
            else:
                load_checkpoint(path, kind)
        except CheckpointError as exc:
            if fetched:
                path.unlink(missing_ok=True)  # the next attempt fetches it again
            where = "promoted" if fetched else "shipped"
            raise PolicyUnavailable(
                f"mode {mode!r}: {label}, the {where} {kind} policy, is unreadable: "
                f"{exc}") from exc
        with self._lock:
            self._checked.add(fingerprint)
