"""``/api/v1/retraining``: schedules and jobs (trainers and admins).

- ``PUT /retraining/schedules/{task}``: when the task retrains by itself (``corrective_episodes``
  K, a 5-field UTC ``cron``, ``enabled``) and the jobs' ``config`` (``retrain_args``,
  ``gate_seeds``, ``gate_margin``, ``gate_max_steps``, ``gate_grasp_handoff``);
  ``GET /retraining/schedules``.
- ``POST /retraining/jobs`` ``{"task"}``: a job now (409 while the task has one queued or
  running); ``GET /retraining/jobs``, ``GET /retraining/jobs/{id}`` (progress, log tail,
  outcome, error); ``POST /retraining/jobs/{id}/cancel``.
"""

from __future__ import annotations

import asyncio
from datetime import datetime
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, Query, status
from pydantic import BaseModel, ConfigDict, Field, field_validator

from server.api.deps import DatabaseDep
from server.api.errors import error_responses
from server.api.params import UUID_PATTERN, TaskName
from server.auth.dependencies import Training
from server.retraining.cron import CronError, CronExpression
from server.retraining.scheduler import request_job
from storage.db import RetrainJob, RetrainSchedule
from storage.db.retrain_jobs import get_job, list_jobs, list_schedules, request_cancel, set_schedule
from storage.errors import ConflictError

router = APIRouter(tags=["retraining"])

JobId = Annotated[str, Path(pattern=UUID_PATTERN, description="Job id, as POST answers it.")]
TaskPath = Annotated[TaskName, Path(description="The task whose policy retrains.")]


RETRAIN_OPTIONS = frozenset({
    "--init", "--weighting", "--dagger-weight", "--epochs", "--learning-rate", "--batch-size",
    "--members", "--input-noise", "--seed", "--threads", "--min-episodes", "--min-steps",
    "--also", "--switcher-min-new", "--switcher-epochs", "--switcher-max-frame-error",
    "--nproc"})
"""The `tandem retrain` options a request may add: how to train. Where it reads and writes
(``--task``, ``--dataset``, ``--database-url``, ``--object-store-url``, ``--out``,
``--no-register``) is the job's and the server's, never a request's."""


class JobConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    retrain_args: list[str] = Field(
        default_factory=list, max_length=64,
        description="Extra arguments of `tandem retrain`, options among: "
                    + ", ".join(f"`{o}`" for o in sorted(RETRAIN_OPTIONS)) + ".")
    gate_seeds: list[int] | None = Field(None, min_length=1, max_length=1000,
                                         description="Default: the server's.")
    gate_margin: float | None = Field(None, ge=0, le=1)
    gate_max_steps: int | None = Field(None, gt=0, le=10000)
    gate_grasp_handoff: bool | None = Field(
        None, description="Whether the gate hands the task policy's grasps to the grasp "
                          "policy, as autonomy sessions do by default. Default: the server's.")


    @field_validator("retrain_args")
    @classmethod
    def _options(cls, value: list[str]) -> list[str]:
        for arg in value:
            option = arg.split("=", 1)[0]
            if arg.startswith("-") and option not in RETRAIN_OPTIONS:
                raise ValueError(f"{option!r} is not an option a request may set; one of "
                                 f"{', '.join(sorted(RETRAIN_OPTIONS))}")
        return value


class ScheduleIn(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    enabled: bool = True
    corrective_episodes: int | None = Field(None, ge=1, description="K: retrain once K "
                                            "corrective episodes finished since the last job.")
    cron: str | None = Field(None, max_length=128, description="5 fields, UTC.")
    config: JobConfig = Field(default_factory=JobConfig)

    @field_validator("cron")
    @classmethod
    def _cron(cls, value: str | None) -> str | None:
        if value is None:
            return None
        try:
            return CronExpression.parse(value).text
        except CronError as exc:
            raise ValueError(str(exc)) from None


class ScheduleOut(BaseModel):
    task: str
    enabled: bool
    corrective_episodes: int | None
    cron: str | None
    cron_fired_at: datetime | None
    config: dict[str, Any]
    updated_at: datetime


class SchedulePage(BaseModel):
    items: list[ScheduleOut]


class JobIn(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    task: TaskName
    config: JobConfig | None = Field(None, description="Default: the task's schedule's.")


class JobOut(BaseModel):
    id: str
    task: str
    trigger: str
    requested_by: str | None
    status: str
    cancel_requested: bool
    claimed_by: str | None
    progress: dict[str, Any] = Field(description="done, total, text.")
    log_tail: str
    dataset_id: str | None
    policy_version_id: str | None
    promoted: bool | None
    result: dict[str, Any] = Field(description="Dataset, version, the gate's figures.")
    error: str | None
    created_at: datetime
    started_at: datetime | None
    ended_at: datetime | None


class JobPage(BaseModel):
    items: list[JobOut]


def _schedule(row: RetrainSchedule) -> ScheduleOut:
    return ScheduleOut(task=row.task, enabled=row.enabled,
                       corrective_episodes=row.corrective_episodes, cron=row.cron,
                       cron_fired_at=row.cron_fired_at, config=row.config,
                       updated_at=row.updated_at)


def _job(row: RetrainJob) -> JobOut:
    def text(value: object) -> str | None:
        return None if value is None else str(value)

    return JobOut(id=str(row.id), task=row.task, trigger=str(row.trigger),
                  requested_by=row.requested_by, status=str(row.status),
                  cancel_requested=row.cancel_requested, claimed_by=row.claimed_by,
                  progress={"done": row.progress_done, "total": row.progress_total,
                            "text": row.progress_text},
                  log_tail=row.log_tail, dataset_id=text(row.dataset_id),
                  policy_version_id=text(row.policy_version_id), promoted=row.promoted,
                  result=row.result, error=row.error, created_at=row.created_at,
                  started_at=row.started_at, ended_at=row.ended_at)


def _config(config: JobConfig | None) -> dict[str, Any] | None:
    return None if config is None else config.model_dump(exclude_none=True)


@router.get("/retraining/schedules", response_model=SchedulePage)
async def get_schedules(principal: Training, database: DatabaseDep) -> SchedulePage:
    """Every task's schedule."""
    def read() -> list[ScheduleOut]:
        with database.read() as tx:
            return [_schedule(r) for r in list_schedules(tx)]

    return SchedulePage(items=await asyncio.to_thread(read))


@router.put("/retraining/schedules/{task}", response_model=ScheduleOut,
            responses=error_responses(400, 422))
async def put_schedule(principal: Training, task: TaskPath, body: ScheduleIn,
                       database: DatabaseDep) -> ScheduleOut:
    """Create or replace the task's schedule (it lives in the database: every server sharing
    it follows it, and it survives restarts)."""
    def write() -> ScheduleOut:
        with database.transaction() as tx:
            return _schedule(set_schedule(tx, task, enabled=body.enabled,
                                          corrective_episodes=body.corrective_episodes,
                                          cron=body.cron, config=_config(body.config)))

    return await asyncio.to_thread(write)


@router.post("/retraining/jobs", status_code=status.HTTP_201_CREATED, response_model=JobOut,
             responses=error_responses(400, (409, "The task has a queued or running job."),
                                       422))
async def create_job(principal: Training, body: JobIn, database: DatabaseDep) -> JobOut:
    """Queue a retraining of the task's policy now; a server's scheduler claims and runs it."""
    try:
        row = await asyncio.to_thread(request_job, database, body.task,
                                      requested_by=principal.name, config=_config(body.config))
    except ConflictError as exc:
        raise HTTPException(409, str(exc)) from None
    return _job(row)


@router.get("/retraining/jobs", response_model=JobPage, responses=error_responses(422))
async def get_jobs(
    principal: Training, database: DatabaseDep,
    task: Annotated[TaskName | None, Query(description="Only this task's.")] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
) -> JobPage:
    """Jobs, newest first."""
    def read() -> list[JobOut]:
        with database.read() as tx:
            return [_job(r) for r in list_jobs(tx, task=task, limit=limit)]

    return JobPage(items=await asyncio.to_thread(read))


@router.get("/retraining/jobs/{job_id}", response_model=JobOut,
            responses=error_responses((404, "No job with this id."), 422))
async def get_one_job(principal: Training, job_id: JobId, database: DatabaseDep) -> JobOut:
    """One job: its progress, log tail and outcome."""
    def read() -> JobOut:
        with database.read() as tx:
            return _job(get_job(tx, job_id))

    return await asyncio.to_thread(read)


@router.post("/retraining/jobs/{job_id}/cancel", response_model=JobOut,
             responses=error_responses((404, "No job with this id."), 422))
async def cancel_job(principal: Training, job_id: JobId, database: DatabaseDep) -> JobOut:
    """Cancel: a queued job at once, a running one at its server's next look (its process is
    stopped; the promoted policy is unchanged). A finished job is answered as it is."""
    def write() -> JobOut:
        with database.transaction() as tx:
            return _job(request_cancel(tx, job_id))

    return await asyncio.to_thread(write)
