"""Read-only listings for trainers and admins: operators, devices, policy versions, datasets,
training runs (writing them is ``tandem train`` / ``tandem eval`` and the routes that freeze
datasets, run training jobs and promote versions)."""

from __future__ import annotations

import asyncio
from datetime import datetime
from typing import Annotated, Any, Generic, TypeVar

from fastapi import APIRouter, Query
from pydantic import BaseModel, Field

from server.api.deps import DatabaseDep
from server.api.errors import error_responses
from server.api.params import KIND_PATTERN, matching
from server.auth.dependencies import Reader
from storage.db import (
    Dataset,
    Device,
    Operator,
    PolicyVersion,
    TrainingRun,
    list_datasets,
    list_devices,
    list_operators,
    list_policy_versions,
    list_training_runs,
)

router = APIRouter(tags=["catalog"])
PolicyKind = Annotated[str | None, Query(
    max_length=64, json_schema_extra={"pattern": KIND_PATTERN},
    description="Only this policy kind (`grasp`, `switcher`, `task_pick_place`, ...)."),
    matching(KIND_PATTERN, "a policy kind (a-z, 0-9, '_.:-', starting with a letter)")]


def _uuid(value: object) -> str | None:
    return None if value is None else str(value)


class OperatorOut(BaseModel):
    id: str = Field(json_schema_extra={"format": "uuid"})
    name: str
    display_name: str | None
    created_at: datetime


class DeviceOut(BaseModel):
    id: str = Field(json_schema_extra={"format": "uuid"})
    operator_id: str | None
    kind: str
    name: str
    created_at: datetime
    updated_at: datetime


class PolicyVersionOut(BaseModel):
    id: str = Field(json_schema_extra={"format": "uuid"})
    kind: str
    version: int
    label: str = Field(description="`kind@version`: what recordings and `policy_version` "
                                   "filters name it by.")
    checkpoint_key: str
    parent_id: str | None
    metrics: dict[str, Any]
    created_at: datetime


class DatasetOut(BaseModel):
    id: str = Field(json_schema_extra={"format": "uuid"})
    name: str
    description: str | None
    filter: dict[str, Any] | None
    created_at: datetime


class TrainingRunOut(BaseModel):
    id: str = Field(json_schema_extra={"format": "uuid"})
    policy_kind: str
    dataset_id: str
    base_version_id: str | None
    produced_version_id: str | None
    status: str
    metrics: dict[str, Any]
    error: str | None
    created_at: datetime
    started_at: datetime | None
    ended_at: datetime | None


T = TypeVar("T")


class Items(BaseModel, Generic[T]):
    items: list[T]


def _operator(row: Operator) -> OperatorOut:
    return OperatorOut(id=str(row.id), name=row.name, display_name=row.display_name,
                       created_at=row.created_at)


def _device(row: Device) -> DeviceOut:
    return DeviceOut(id=str(row.id), operator_id=_uuid(row.operator_id), kind=row.kind,
                     name=row.name, created_at=row.created_at, updated_at=row.updated_at)


def _version(row: PolicyVersion) -> PolicyVersionOut:
    return PolicyVersionOut(id=str(row.id), kind=row.kind, version=row.version, label=row.label,
                            checkpoint_key=row.checkpoint_key, parent_id=_uuid(row.parent_id),
                            metrics=dict(row.metrics), created_at=row.created_at)


def _dataset(row: Dataset) -> DatasetOut:
    return DatasetOut(id=str(row.id), name=row.name, description=row.description,
                      filter=dict(row.filter) if row.filter is not None else None,
                      created_at=row.created_at)


def _run(row: TrainingRun) -> TrainingRunOut:
    return TrainingRunOut(id=str(row.id), policy_kind=row.policy_kind,
                          dataset_id=str(row.dataset_id), base_version_id=_uuid(
                              row.base_version_id),
                          produced_version_id=_uuid(row.produced_version_id),
                          status=str(row.status), metrics=dict(row.metrics), error=row.error,
                          created_at=row.created_at, started_at=row.started_at,
                          ended_at=row.ended_at)


@router.get("/operators", response_model=Items[OperatorOut])
async def operators(principal: Reader, database: DatabaseDep) -> Items[OperatorOut]:
    """Every operator the index knows, by name."""
    def query() -> list[OperatorOut]:
        with database.read() as tx:
            return [_operator(row) for row in list_operators(tx)]
    return Items[OperatorOut](items=await asyncio.to_thread(query))


@router.get("/devices", response_model=Items[DeviceOut])
async def devices(principal: Reader, database: DatabaseDep) -> Items[DeviceOut]:
    """Every registered input device."""
    def query() -> list[DeviceOut]:
        with database.read() as tx:
            return [_device(row) for row in list_devices(tx)]
    return Items[DeviceOut](items=await asyncio.to_thread(query))


@router.get("/policy-versions", response_model=Items[PolicyVersionOut],
            responses=error_responses(422))
async def policy_versions(principal: Reader, database: DatabaseDep, kind: PolicyKind = None
                          ) -> Items[PolicyVersionOut]:
    """Registered policy versions (checkpoints), by kind and version."""
    def query() -> list[PolicyVersionOut]:
        with database.read() as tx:
            return [_version(row) for row in list_policy_versions(tx, kind=kind)]
    return Items[PolicyVersionOut](items=await asyncio.to_thread(query))


@router.get("/datasets", response_model=Items[DatasetOut])
async def datasets(principal: Reader, database: DatabaseDep) -> Items[DatasetOut]:
    """Frozen datasets, with the filter each was selected by."""
    def query() -> list[DatasetOut]:
        with database.read() as tx:
            return [_dataset(row) for row in list_datasets(tx)]
    return Items[DatasetOut](items=await asyncio.to_thread(query))


@router.get("/training-runs", response_model=Items[TrainingRunOut],
            responses=error_responses(422))
async def training_runs(principal: Reader, database: DatabaseDep, policy_kind: PolicyKind = None
                        ) -> Items[TrainingRunOut]:
    """Training runs, newest first."""
    def query() -> list[TrainingRunOut]:
        with database.read() as tx:
            return [_run(row) for row in list_training_runs(tx, policy_kind=policy_kind)]
    return Items[TrainingRunOut](items=await asyncio.to_thread(query))
