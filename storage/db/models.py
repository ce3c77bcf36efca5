"""The database index of everything Tandem collects.

The index says what exists and who controlled it; the per-step data lives in MCAP recordings in
the object store (``EpisodeRow.recording_key``). Ids are UUIDv7 (:mod:`storage.db.ids`),
timestamps are aware UTC (:mod:`storage.db.types`). Models have no ORM relationships on
purpose: repositories run explicit queries, so a detached row never lazy-loads behind the
caller's back.

Three models are named for what they are not: ``CollectionSession`` is no database session,
``EpisodeRow`` is the index's row of an episode (not the worker's bookkeeping of the episode it
runs, nor an API body), and ``EventRow`` the index's row of an event (not the wire's
``protocol.Event`` nor a recording's ``EpisodeEvent``).
"""

from __future__ import annotations

import uuid
from datetime import datetime
from typing import Any

from sqlalchemy import (
    BigInteger,
    CheckConstraint,
    ForeignKey,
    Index,
    Integer,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import Mapped, mapped_column

from storage.db.base import Base, string_enum
from storage.db.ids import new_id
from storage.db.types import utc_now
from storage.db.vocabulary import (
    ControlSource,
    EpisodeStatus,
    SessionStatus,
    TrainingRunStatus,
)

KEY_LENGTH = 512  # object-store keys


def _id_column() -> Mapped[uuid.UUID]:
    return mapped_column(primary_key=True, default=new_id)


def _created_column() -> Mapped[datetime]:
    return mapped_column(default=utc_now)


class Operator(Base):
    """A person who teleoperates; calibration is kept per (operator, device)."""

    __tablename__ = "operators"

    id: Mapped[uuid.UUID] = _id_column()
    name: Mapped[str] = mapped_column(String(128), unique=True)
    display_name: Mapped[str | None] = mapped_column(String(256))
    created_at: Mapped[datetime] = _created_column()


class Device(Base):
    """An input device (VR headset hand tracking, 6-DoF controller).

    Its calibration lives in `calibrations`, keyed by (operator, device kind, model), so that an
    operator does not recalibrate at every start (Bunny-VisionPro re-averages at
    every start; GELLO loses offsets on a power cycle).
    """

    __tablename__ = "devices"
    __table_args__ = (UniqueConstraint("operator_id", "kind", "name"),)

    id: Mapped[uuid.UUID] = _id_column()
    operator_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("operators.id", ondelete="SET NULL"), index=True
    )
    kind: Mapped[str] = mapped_column(String(64))
    name: Mapped[str] = mapped_column(String(128))
    created_at: Mapped[datetime] = _created_column()
    updated_at: Mapped[datetime] = mapped_column(default=utc_now, onupdate=utc_now)


class CollectionSession(Base):
    """One operator working one task on one robot in one mode; holds many episodes.

    Named ``CollectionSession`` (table ``sessions``) so it never reads like a database session.
    """

    __tablename__ = "sessions"

    id: Mapped[uuid.UUID] = _id_column()
    operator_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("operators.id", ondelete="SET NULL"), index=True
    )
    device_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("devices.id", ondelete="SET NULL"), index=True
    )
    task: Mapped[str] = mapped_column(String(128), index=True)
    robot: Mapped[str] = mapped_column(String(128), index=True)
    mode: Mapped[str] = mapped_column(String(64), index=True)
    seed: Mapped[int | None] = mapped_column(BigInteger)
    status: Mapped[SessionStatus] = mapped_column(
        string_enum(SessionStatus, "session_status"), default=SessionStatus.STARTING, index=True
    )
    config: Mapped[dict[str, Any]] = mapped_column(default=dict)
    created_at: Mapped[datetime] = mapped_column(default=utc_now, index=True)
    started_at: Mapped[datetime | None]
    ended_at: Mapped[datetime | None]
    end_reason: Mapped[str | None] = mapped_column(Text)
    server_id: Mapped[str | None] = mapped_column(String(64), index=True)
    """The server whose worker runs it (`storage.db.server_models`); None: recorded before
    servers were (migration 0011)."""


class EpisodeRow(Base):
    """One reset-to-end attempt at the task, recorded in one MCAP object.

    task / robot / mode are copied from the session so that filters and exports need no join
    and an episode row is self-describing.
    """

    __tablename__ = "episodes"
    __table_args__ = (
        UniqueConstraint("session_id", "index_in_session"),
        CheckConstraint("step_count >= 0", name="step_count_non_negative"),
    )

    id: Mapped[uuid.UUID] = _id_column()
    session_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("sessions.id", ondelete="CASCADE"), index=True
    )
    index_in_session: Mapped[int] = mapped_column(Integer)  # 0-based
    task: Mapped[str] = mapped_column(String(128), index=True)
    robot: Mapped[str] = mapped_column(String(128), index=True)
    mode: Mapped[str] = mapped_column(String(64), index=True)
    seed: Mapped[int | None] = mapped_column(BigInteger)
    reset_options: Mapped[dict[str, Any]] = mapped_column(default=dict)
    status: Mapped[EpisodeStatus] = mapped_column(
        string_enum(EpisodeStatus, "episode_status"), default=EpisodeStatus.RUNNING, index=True
    )
    failure_reason: Mapped[str | None] = mapped_column(Text)
    recording_key: Mapped[str | None] = mapped_column(String(KEY_LENGTH))
    step_count: Mapped[int] = mapped_column(Integer, default=0)
    control_hz: Mapped[float | None]
    sim_duration_s: Mapped[float | None]
    started_at: Mapped[datetime] = mapped_column(default=utc_now, index=True)
    ended_at: Mapped[datetime | None] = mapped_column(index=True)
    extra: Mapped[dict[str, Any]] = mapped_column(default=dict)
    # A rewind's branch (migration 0009): this episode continues the episode it names (whose
    # status is ``rewound``) from the state before that episode's step `rewound_from_step`.
    # The other direction is the query "episodes rewound from this one".
    rewound_from_episode_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("episodes.id", ondelete="SET NULL"), index=True
    )
    rewound_from_step: Mapped[int | None] = mapped_column(Integer)


class ControlSegment(Base):
    """A run of consecutive steps ``[start_step, end_step)`` under one control source, trigger,
    arm source and hand source (a boundary wherever any of them changes).

    ``source`` is who held the robot's authority; ``arm_source`` and ``hand_source`` who
    produced each part's command (the copilot: ``human``, ``human``, ``policy:hand``). Rows from
    before migration 0006 have both parts under ``source``.

    Segments of an episode tile it without gaps: opening a segment closes the previous one, and
    finishing the episode closes the last. ``end_step`` is NULL while the segment is open.
    """

    __tablename__ = "control_segments"
    __table_args__ = (
        UniqueConstraint("episode_id", "ordinal"),
        CheckConstraint("start_step >= 0", name="start_step_non_negative"),
        CheckConstraint("end_step IS NULL OR end_step >= start_step", name="end_after_start"),
        Index(None, "episode_id", "source"),  # the control-source filters and statistics
    )

    id: Mapped[uuid.UUID] = _id_column()
    episode_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("episodes.id", ondelete="CASCADE"), index=True
    )
    ordinal: Mapped[int] = mapped_column(Integer)  # 0-based position in its episode
    source: Mapped[ControlSource] = mapped_column(string_enum(ControlSource, "control_source"))
    arm_source: Mapped[ControlSource] = mapped_column(
        string_enum(ControlSource, "arm_control_source"))
    hand_source: Mapped[ControlSource] = mapped_column(
        string_enum(ControlSource, "hand_control_source"))
    trigger: Mapped[str] = mapped_column(String(128))
    start_step: Mapped[int] = mapped_column(Integer)
    end_step: Mapped[int | None] = mapped_column(Integer)
    start_sim_time: Mapped[float | None]
    end_sim_time: Mapped[float | None]
    started_at: Mapped[datetime] = mapped_column(default=utc_now)
    ended_at: Mapped[datetime | None]
    # The policy (or switcher-selected grasp policy) that drove this segment, when one did.
    policy_version_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("policy_versions.id", ondelete="SET NULL"), index=True
    )


class EventRow(Base):
    """Something that happened at a point in time: a control change, a takeover, a failure...

    ``kind`` is an `EventKind` or another short identifier (the set is open); a ``failure``
    event's payload carries its ``reason``. Session-level events (operator disconnected) have
    no episode.
    """

    __tablename__ = "events"
    __table_args__ = (Index(None, "episode_id", "step"),)

    id: Mapped[uuid.UUID] = _id_column()
    session_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("sessions.id", ondelete="CASCADE"), index=True
    )
    episode_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("episodes.id", ondelete="CASCADE")
    )
    kind: Mapped[str] = mapped_column(String(64), index=True)
    step: Mapped[int | None] = mapped_column(Integer)
    sim_time: Mapped[float | None]
    occurred_at: Mapped[datetime] = mapped_column(default=utc_now)
    payload: Mapped[dict[str, Any]] = mapped_column(default=dict)


class PolicyVersion(Base):
    """A trained checkpoint of one policy kind; versions count up from 1 within a kind."""

    __tablename__ = "policy_versions"
    __table_args__ = (
        UniqueConstraint("kind", "version"),
        CheckConstraint("version >= 1", name="version_positive"),
    )

    id: Mapped[uuid.UUID] = _id_column()
    kind: Mapped[str] = mapped_column(String(64))  # grasp, switcher, task:pick_place, ...
    version: Mapped[int] = mapped_column(Integer)
    checkpoint_key: Mapped[str] = mapped_column(String(KEY_LENGTH))
    metrics: Mapped[dict[str, Any]] = mapped_column(default=dict)
    # The version this one was fine-tuned from: the DAgger lineage of a policy.
    parent_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("policy_versions.id", ondelete="SET NULL")
    )
    created_at: Mapped[datetime] = _created_column()

    @property
    def label(self) -> str:
        """``kind@version``, the string recordings carry as ``policy_version``."""
        return f"{self.kind}@{self.version}"


class Dataset(Base):
    """A named, frozen set of episodes to train on.

    Membership is materialised (``dataset_episodes``) when the dataset is built, so retraining on
    the same dataset later sees the same episodes; ``filter`` records how it was selected.
    """

    __tablename__ = "datasets"

    id: Mapped[uuid.UUID] = _id_column()
    name: Mapped[str] = mapped_column(String(128), unique=True)
    description: Mapped[str | None] = mapped_column(Text)
    filter: Mapped[dict[str, Any] | None]
    created_at: Mapped[datetime] = _created_column()
    # A dataset version (migration 0010, `storage.dataset_versions`): the SHA-256 of its
    # manifest (which steps of which recordings, with their digests), so two freezes of the
    # same data find one row; NULL on plain datasets made by `create_dataset`.
    content_hash: Mapped[str | None] = mapped_column(String(64), unique=True, index=True)
    task: Mapped[str | None] = mapped_column(String(128), index=True)
    robot: Mapped[str | None] = mapped_column(String(128))
    episode_count: Mapped[int | None] = mapped_column(Integer)
    step_count: Mapped[int | None] = mapped_column(Integer)
    steps_by_source: Mapped[dict[str, Any] | None]
    manifest: Mapped[dict[str, Any] | None]


class DatasetEpisode(Base):
    __tablename__ = "dataset_episodes"

    dataset_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("datasets.id", ondelete="CASCADE"), primary_key=True
    )
    episode_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("episodes.id", ondelete="CASCADE"), primary_key=True, index=True
    )
    added_at: Mapped[datetime] = _created_column()


class TrainingRun(Base):
    """One training job: a policy kind trained on a dataset, possibly producing a version."""

    __tablename__ = "training_runs"

    id: Mapped[uuid.UUID] = _id_column()
    policy_kind: Mapped[str] = mapped_column(String(64), index=True)
    dataset_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("datasets.id", ondelete="RESTRICT"), index=True
    )
    base_version_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("policy_versions.id", ondelete="SET NULL")
    )
    status: Mapped[TrainingRunStatus] = mapped_column(
        string_enum(TrainingRunStatus, "training_run_status"),
        default=TrainingRunStatus.QUEUED,
        index=True,
    )
    config: Mapped[dict[str, Any]] = mapped_column(default=dict)
    metrics: Mapped[dict[str, Any]] = mapped_column(default=dict)
    produced_version_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("policy_versions.id", ondelete="SET NULL")
    )
    error: Mapped[str | None] = mapped_column(Text)
    created_at: Mapped[datetime] = _created_column()
    started_at: Mapped[datetime | None]
    ended_at: Mapped[datetime | None]
