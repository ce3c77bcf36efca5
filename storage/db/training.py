"""Training runs: a policy kind trained on a dataset, queued -> running -> finished."""

from __future__ import annotations

import uuid
from datetime import datetime
from typing import Any

from sqlalchemy import select

from storage.db.database import Transaction
from storage.db.models import Dataset, PolicyVersion, TrainingRun
from storage.db.rows import fetch, insert, json_object
from storage.db.types import require_utc, utc_now
from storage.db.vocabulary import (
    FINISHED_TRAINING_STATUSES,
    TrainingRunStatus,
    parse_enum,
    validate_identifier,
)
from storage.errors import InvalidStateError, InvalidValueError


def create_training_run(
    tx: Transaction,
    *,
    policy_kind: str,
    dataset_id: uuid.UUID | str,
    base_version_id: uuid.UUID | str | None = None,
    config: dict[str, Any] | None = None,
) -> TrainingRun:
    """A ``queued`` run that will train ``policy_kind`` on the dataset, from ``base_version_id``."""
    validate_identifier(policy_kind, "policy kind")
    dataset = fetch(tx, Dataset, dataset_id)
    base = None if base_version_id is None else fetch(tx, PolicyVersion, base_version_id)
    if base is not None and base.kind != policy_kind:
        raise InvalidValueError(f"base version {base.label} is not a {policy_kind} policy")
    row = TrainingRun(
        policy_kind=policy_kind,
        dataset_id=dataset.id,
        base_version_id=None if base is None else base.id,
        status=TrainingRunStatus.QUEUED,
        config=json_object(config, "config"),
        metrics={},
    )
    return insert(tx, row, "training run id collision")


def start_training_run(
    tx: Transaction, run_id: uuid.UUID | str, *, at: datetime | None = None
) -> TrainingRun:
    """queued -> running."""
    run = fetch(tx, TrainingRun, run_id, for_update=True)
    if run.status != TrainingRunStatus.QUEUED:
        raise InvalidStateError(f"training run {run.id} is {run.status}, not queued")
    run.status = TrainingRunStatus.RUNNING
    run.started_at = utc_now() if at is None else require_utc(at, "at")
    tx.flush()
    return run


def finish_training_run(
    tx: Transaction,
    run_id: uuid.UUID | str,
    *,
    status: TrainingRunStatus | str,
    metrics: dict[str, Any] | None = None,
    produced_version_id: uuid.UUID | str | None = None,
    error: str | None = None,
    at: datetime | None = None,
) -> TrainingRun:
    """End a queued or running run as succeeded, failed or cancelled.

    ``produced_version_id`` (a version of the run's policy kind) is allowed only on success.
    """
    outcome = parse_enum(TrainingRunStatus, status, "training run status")
    if outcome not in FINISHED_TRAINING_STATUSES:
        raise InvalidValueError(f"a run finishes as succeeded, failed or cancelled, not {outcome}")
    run = fetch(tx, TrainingRun, run_id, for_update=True)
    if run.status in FINISHED_TRAINING_STATUSES:
        raise InvalidStateError(f"training run {run.id} already finished as {run.status}")
    if produced_version_id is not None:
        if outcome != TrainingRunStatus.SUCCEEDED:
            raise InvalidValueError("only a succeeded run produces a policy version")
        version = fetch(tx, PolicyVersion, produced_version_id)
        if version.kind != run.policy_kind:
            raise InvalidValueError(f"{version.label} is not a {run.policy_kind} policy")
        run.produced_version_id = version.id
    run.status = outcome
    run.metrics = json_object(metrics, "metrics") or run.metrics
    run.error = error
    run.ended_at = utc_now() if at is None else require_utc(at, "at")
    tx.flush()
    return run


def get_training_run(tx: Transaction, run_id: uuid.UUID | str) -> TrainingRun:
    return fetch(tx, TrainingRun, run_id)


def list_training_runs(
    tx: Transaction,
    *,
    policy_kind: str | None = None,
    status: TrainingRunStatus | str | None = None,
    limit: int | None = 100,
) -> list[TrainingRun]:
    """Runs, newest first."""
    query = select(TrainingRun).order_by(TrainingRun.created_at.desc(), TrainingRun.id.desc())
    if policy_kind is not None:
        query = query.where(TrainingRun.policy_kind == policy_kind)
    if status is not None:
        query = query.where(TrainingRun.status == parse_enum(TrainingRunStatus, status, "status"))
    if limit is not None:
        query = query.limit(limit)
    return list(tx.scalars(query))
