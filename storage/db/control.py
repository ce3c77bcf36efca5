"""Provenance in the index: control segments (who drove which steps) and events.

The recording holds the per-step sources (overall, arm, hand); the segments summarise them as
intervals so that "episodes with corrections" or "steps under the grasp policy" are SQL
queries, not file scans. A segment is a run of steps that agree on the overall source, the
trigger and both part sources, as the recording's runs are (`storage.recording.provenance`).
"""

from __future__ import annotations

import uuid
from datetime import datetime
from typing import Any

from sqlalchemy import select

from storage.db.database import Transaction
from storage.db.models import CollectionSession, ControlSegment, EpisodeRow, EventRow, PolicyVersion
from storage.db.rows import as_uuid, fetch, insert, json_object, non_negative_int, optional_float
from storage.db.types import require_utc, utc_now
from storage.db.vocabulary import (
    ControlSource,
    EpisodeStatus,
    EventKind,
    canonical_event_kind,
    event_kind_spellings,
    parse_enum,
    part_source_fields,
    validate_identifier,
    validate_trigger,
)
from storage.errors import InvalidStateError, InvalidValueError

# Event kinds are protocol.vocabulary.EventKind (the index's control events were called
# control_change before migration 0004; append_event and list_events accept that name still).


def append_control_segment(
    tx: Transaction,
    episode_id: uuid.UUID | str,
    *,
    source: ControlSource | str,
    trigger: str,
    start_step: int,
    start_sim_time: float | None = None,
    started_at: datetime | None = None,
    policy_version_id: uuid.UUID | str | None = None,
    record_event: bool = True,
    details: dict[str, Any] | None = None,
    arm_source: ControlSource | str | None = None,
    hand_source: ControlSource | str | None = None,
) -> ControlSegment:
    """Hand control to ``source`` from ``start_step`` on; the open segment ends there.

    ``arm_source`` and ``hand_source`` say who produces each part's command (None: ``source``,
    one source for the whole robot). Segments tile the episode: the previous segment becomes
    ``[its start, start_step)``; an open segment that has no step yet (``start_step`` equals
    its start) is replaced instead, so that no segment is empty; a change that repeats the open
    segment's four words (and policy) continues it, so that segments are the recording's runs.
    ``start_step`` may not go back before the open segment's start. With ``record_event`` a
    ``control`` event (previous source, new source, trigger, and the part sources where one
    differs from ``source``) is appended too; ``details`` (the arbiter's state, the policy
    versions, the switch threshold...) go into its payload beside those, which they cannot
    overwrite.
    """
    control = parse_enum(ControlSource, source, "control source")
    arm = control if arm_source is None else parse_enum(ControlSource, arm_source, "arm source")
    hand = control if hand_source is None else parse_enum(ControlSource, hand_source,
                                                          "hand source")
    validate_trigger(trigger)
    step = non_negative_int(start_step, "start_step")
    sim_time = optional_float(start_sim_time, "start_sim_time")
    moment = utc_now() if started_at is None else require_utc(started_at, "started_at")
    extra = json_object(details, "details")  # checked before anything is written
    episode = fetch(tx, EpisodeRow, episode_id, for_update=True)
    if episode.status != EpisodeStatus.RUNNING:
        raise InvalidStateError(f"episode {episode.id} is {episode.status}, not running")
    version_id = None
    if policy_version_id is not None:
        version_id = fetch(tx, PolicyVersion, policy_version_id).id
    previous = current_control_segment(tx, episode.id)
    previous_source = None if previous is None else previous.source
    if previous is not None and step < previous.start_step:
        raise InvalidValueError(
            f"start_step {step} is before the open segment's start {previous.start_step}"
        )
    if previous is not None and (previous.source, previous.trigger, previous.arm_source,
                                 previous.hand_source, previous.policy_version_id) == (
                                     control, trigger, arm, hand, version_id):
        # The arbiter changed state but not who drives what, nor why (the human keeps the
        # arm when the hand lets go of a held grasp): the recording's run goes on, and so does
        # the segment.
        segment = previous
    elif previous is not None and step == previous.start_step:
        # The open segment drove no step (e.g. the hold an episode starts in, left at once when
        # the operator's first input arrives): it is replaced, so no segment is ever empty.
        segment = previous
        segment.source, segment.trigger, segment.policy_version_id = control, trigger, version_id
        segment.arm_source, segment.hand_source = arm, hand
        if sim_time is not None:
            segment.start_sim_time = sim_time
        tx.flush()
    else:
        if previous is not None:
            _close(previous, step, sim_time, moment)
        segment = ControlSegment(
            episode_id=episode.id,
            ordinal=0 if previous is None else previous.ordinal + 1,
            source=control,
            arm_source=arm,
            hand_source=hand,
            trigger=trigger,
            start_step=step,
            start_sim_time=sim_time,
            started_at=moment,
            policy_version_id=version_id,
        )
        insert(tx, segment, f"control segment {segment.ordinal} of episode {episode.id} exists")
    if record_event:
        append_event(
            tx,
            kind=EventKind.CONTROL,
            episode_id=episode.id,
            step=step,
            sim_time=sim_time,
            occurred_at=moment,
            payload={
                **extra,
                "source": control.value,
                "previous_source": None if previous_source is None else previous_source.value,
                "trigger": trigger,
                "segment": segment.ordinal,
                **part_source_fields(control, arm, hand),
            },
        )
    return segment



def current_control_segment(tx: Transaction, episode_id: uuid.UUID | str) -> ControlSegment | None:
    """The open (last) segment of the episode, or ``None`` before the first."""
    query = (
        select(ControlSegment)
        .where(ControlSegment.episode_id == as_uuid(episode_id, "episode_id"))
        .where(ControlSegment.end_step.is_(None))
        .order_by(ControlSegment.ordinal.desc())
        .limit(1)
    )
    return tx.scalars(query).one_or_none()


def list_control_segments(tx: Transaction, episode_id: uuid.UUID | str) -> list[ControlSegment]:
    """The episode's segments in order."""
    query = (
        select(ControlSegment)
        .where(ControlSegment.episode_id == as_uuid(episode_id, "episode_id"))
        .order_by(ControlSegment.ordinal)
    )
    return list(tx.scalars(query))


def close_open_segment(
    tx: Transaction,
    episode_id: uuid.UUID,
    end_step: int,
    end_sim_time: float | None,
    ended_at: datetime,
) -> None:
    """End the open segment at ``end_step`` (the episode ended); used by ``storage.db.episodes``."""
    segment = current_control_segment(tx, episode_id)
    if segment is None:
        return
    if end_step <= segment.start_step:
        # It drove no step (control changed on the episode's last tick, or the index lags a
        # crashed recording, which reconciliation rebuilds): no segment is ever empty.
        tx.delete(segment)
        tx.flush()
        return
    _close(segment, end_step, end_sim_time, ended_at)


def append_event(
    tx: Transaction,
    *,
    kind: str,
    session_id: uuid.UUID | str | None = None,
    episode_id: uuid.UUID | str | None = None,
    step: int | None = None,
    sim_time: float | None = None,
    payload: dict[str, Any] | None = None,
    occurred_at: datetime | None = None,
) -> EventRow:
    """Record an event. Give ``episode_id`` (its session is implied) or just ``session_id``.

    ``kind`` is a short identifier (an `EventKind` such as ``control``, ``failure`` or
    ``operator_disconnected``, or another: ``takeover``...); a ``failure`` event must carry
    ``payload["reason"]``. A legacy name is stored under its current one (``control_change``
    as ``control``), so that the index holds one name per kind.
    """
    kind = canonical_event_kind(validate_identifier(kind, "event kind"))
    body = json_object(payload, "payload")
    if kind == EventKind.FAILURE and not (isinstance(body.get("reason"), str) and body["reason"]):
        raise InvalidValueError("a failure event's payload must carry a non-empty 'reason'")
    if episode_id is None and session_id is None:
        raise InvalidValueError("an event needs an episode_id or a session_id")
    episode = None if episode_id is None else fetch(tx, EpisodeRow, episode_id)
    if episode is not None:
        if session_id is not None and as_uuid(session_id, "session_id") != episode.session_id:
            raise InvalidValueError(f"episode {episode.id} is not in session {session_id}")
        owner = episode.session_id
    else:
        owner = fetch(tx, CollectionSession, session_id).id  # type: ignore[arg-type]
    event = EventRow(
        session_id=owner,
        episode_id=None if episode is None else episode.id,
        kind=kind,
        step=None if step is None else non_negative_int(step, "step"),
        sim_time=optional_float(sim_time, "sim_time"),
        occurred_at=utc_now() if occurred_at is None else require_utc(occurred_at, "occurred_at"),
        payload=body,
    )
    return insert(tx, event, "event id collision")


def list_events(
    tx: Transaction,
    *,
    session_id: uuid.UUID | str | None = None,
    episode_id: uuid.UUID | str | None = None,
    kind: str | None = None,
    limit: int | None = None,
) -> list[EventRow]:
    """Events of a session or an episode (or of a kind), in the order they happened.

    ``kind`` may be a legacy name (``control_change``): it finds the events of its kind
    under any name they were stored with."""
    query = select(EventRow)
    if session_id is not None:
        query = query.where(EventRow.session_id == as_uuid(session_id, "session_id"))
    if episode_id is not None:
        query = query.where(EventRow.episode_id == as_uuid(episode_id, "episode_id"))
    if kind is not None:
        query = query.where(EventRow.kind.in_(sorted(event_kind_spellings(kind))))
    query = query.order_by(EventRow.occurred_at, EventRow.id)
    if limit is not None:
        query = query.limit(non_negative_int(limit, "limit"))
    return list(tx.scalars(query))


def _close(
    segment: ControlSegment, end_step: int, end_sim_time: float | None, at: datetime
) -> None:
    segment.end_step = end_step
    segment.end_sim_time = end_sim_time
    segment.ended_at = at
