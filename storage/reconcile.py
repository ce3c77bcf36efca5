"""One truth: an episode's index rows rebuilt from its recording.

The recording is the primary data (every step, with who drove it); the database index
summarises it (step count, control segments, outcome) so that queries need no file scans. The
server writes the index live from the worker's events, and those can be lost or cut short by a
crash of the server or the worker. So whenever a recording is finished — closed normally, or
recovered after a crash — :func:`reconcile_episode` rewrites the episode's row and its control
segments from the file: afterwards ``steps``, the segments (their overall, arm and hand
sources, trigger and steps) and so ``steps_by_source`` and ``steps_by_part`` equal what the file
holds, and the outcome in the index is the outcome word in the file. A segment a policy drove
names the registered version its steps recorded (none for a shipped checkpoint).

Control-change *events* are history (what the arbiter said, with its details) and are kept as
they were written.
"""

from __future__ import annotations

import uuid

from sqlalchemy import delete

from storage.db.database import Transaction
from storage.db.models import ControlSegment, EpisodeRow
from storage.db.policies import driving_version_id
from storage.db.rows import fetch
from storage.db.types import utc_from_ns, utc_now
from storage.db.vocabulary import ControlSource, EpisodeStatus, parse_enum
from storage.recording.provenance import RecordedProvenance

#: ``EpisodeRow.extra`` key saying the row was last rebuilt from its recording (and from which).
RECONCILED_KEY = "reconciled_from"


def reconcile_episode(
    tx: Transaction,
    episode_id: uuid.UUID | str,
    recorded: RecordedProvenance,
    *,
    failure_reason: str | None = None,
    recording_key: str | None = None,
) -> EpisodeRow:
    """Make the episode's row and control segments say what ``recorded`` says.

    ``failure_reason`` replaces the file's reason when the caller knows more (the server knows
    the worker's exit code; the file only that its recorder died). A file without an outcome
    record is ``interrupted``. Idempotent: reconciling twice writes the same rows.
    """
    episode = fetch(tx, EpisodeRow, episode_id, for_update=True)
    status = parse_enum(EpisodeStatus, recorded.outcome or EpisodeStatus.INTERRUPTED.value,
                        "recorded outcome")
    if status == EpisodeStatus.RUNNING:  # a file never says that; refuse rather than reopen
        status = EpisodeStatus.INTERRUPTED
    tx.execute(delete(ControlSegment).where(ControlSegment.episode_id == episode.id))
    tx.flush()
    for ordinal, run in enumerate(recorded.runs):
        tx.add(ControlSegment(
            episode_id=episode.id, ordinal=ordinal,
            source=parse_enum(ControlSource, run.source, "control source"), trigger=run.trigger,
            arm_source=parse_enum(ControlSource, run.arm_source, "arm source"),
            hand_source=parse_enum(ControlSource, run.hand_source, "hand source"),
            start_step=run.start_step, end_step=run.end_step,
            start_sim_time=run.start_sim_time, end_sim_time=run.end_sim_time,
            started_at=max(utc_from_ns(run.start_wall_ns), episode.started_at),
            ended_at=max(utc_from_ns(run.end_wall_ns), episode.started_at),
            policy_version_id=driving_version_id(tx, run.policy_version, run.source,
                                                 run.arm_source, run.hand_source),
        ))
    episode.status = status
    episode.step_count = recorded.steps
    episode.sim_duration_s = recorded.sim_duration_s
    if status == EpisodeStatus.SUCCEEDED:
        episode.failure_reason = None
    else:
        episode.failure_reason = failure_reason or recorded.failure_reason or None
    if episode.ended_at is None:
        last_wall = recorded.runs[-1].end_wall_ns if recorded.runs else None
        episode.ended_at = max(utc_from_ns(last_wall) if last_wall else utc_now(),
                               episode.started_at)
    if recording_key is not None:
        episode.recording_key = recording_key
    # A new dict: the JSON column only notices assignment, not mutation.
    episode.extra = {**(episode.extra or {}), RECONCILED_KEY: recorded.path.name}
    tx.flush()
    return episode


__all__ = ["RECONCILED_KEY", "reconcile_episode"]
