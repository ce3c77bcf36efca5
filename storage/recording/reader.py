"""Reading finished (or recovered) recordings back: metadata, steps, events, outcome.

Steps are streamed (one chunk in memory at a time), so a long episode can be exported or
trained on without loading it whole.
"""

from __future__ import annotations

import json
import os
from collections.abc import Generator, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO, NamedTuple

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import SeekingReader, make_reader

from protocol.vocabulary import event_kind_spellings
from storage.recording import codec
from storage.recording.durable import PARTIAL_SUFFIX
from storage.recording.errors import RecordingFormatError
from storage.recording.schemas import (
    META_FORMAT,
    META_RECORD,
    OUTCOME_RECORD,
    TOPIC_ENV_STATE,
    TOPIC_EVENT,
    TOPIC_POINTS,
    TOPIC_STEP,
)
from storage.recording.step import EpisodeEvent, EpisodeMeta, StepRecord

#: Everything a broken or foreign file can raise while being read; mapped to RecordingFormatError.
_READ_ERRORS = (McapError, EOFError, ValueError, KeyError, OSError, AssertionError)


@dataclass(frozen=True)
class RecordingInfo:
    """A recording's metadata and how it ended, read from its summary and metadata records."""

    path: Path
    meta: EpisodeMeta
    outcome: str | None  # None: the file has no outcome record
    failure_reason: str | None
    step_count: int
    event_count: int
    recovery: dict[str, str] | None  # the ``tandem.recovery`` record, if recovery wrote it
    final_env_state: dict[str, np.ndarray] | None


def _check_finished(path: Path) -> None:
    if path.name.endswith(PARTIAL_SUFFIX):
        raise RecordingFormatError(
            f"{path} is an unfinished recording; run recover_interrupted() on its directory first"
        )
    if not path.is_file():
        raise RecordingFormatError(f"no recording at {path}")


@contextmanager
def _open_reader(path: Path) -> Iterator[SeekingReader]:
    with open(path, "rb") as stream:
        reader = _make(stream, path)
        yield reader


def _make(stream: IO[bytes], path: Path) -> SeekingReader:
    try:
        reader = make_reader(stream)
        if reader.get_summary() is None:
            raise RecordingFormatError(f"{path} has no MCAP summary")
    except _READ_ERRORS as exc:
        raise RecordingFormatError(f"{path} is not a readable MCAP file: {exc}") from exc
    assert isinstance(reader, SeekingReader)
    return reader


def _metadata(reader: SeekingReader, path: Path) -> dict[str, dict[str, str]]:
    try:
        return {record.name: dict(record.metadata) for record in reader.iter_metadata()}
    except _READ_ERRORS as exc:
        raise RecordingFormatError(f"cannot read the metadata of {path}: {exc}") from exc


def meta_from_record(record: dict[str, str], path: Path) -> EpisodeMeta:
    """``EpisodeMeta`` of a ``tandem.episode`` metadata record."""
    if record.get("format") != META_FORMAT:
        raise RecordingFormatError(
            f"{path}: unsupported episode format {record.get('format')!r} (want {META_FORMAT})"
        )
    try:
        return EpisodeMeta.from_dict(json.loads(record["json"]))
    except (KeyError, ValueError) as exc:
        raise RecordingFormatError(f"{path}: malformed episode metadata: {exc}") from exc


def _episode_meta(records: dict[str, dict[str, str]], path: Path) -> EpisodeMeta:
    if META_RECORD not in records:
        raise RecordingFormatError(f"{path} is not a Tandem recording (no {META_RECORD})")
    return meta_from_record(records[META_RECORD], path)


def read_meta(path: str | os.PathLike[str]) -> EpisodeMeta:
    """The ``EpisodeMeta`` of a finished recording."""
    path = Path(path)
    _check_finished(path)
    with _open_reader(path) as reader:
        return _episode_meta(_metadata(reader, path), path)


def read_recording_info(path: str | os.PathLike[str]) -> RecordingInfo:
    """Metadata, outcome, counts and the final env state of a finished recording."""
    path = Path(path)
    _check_finished(path)
    with _open_reader(path) as reader:
        records = _metadata(reader, path)
        meta = _episode_meta(records, path)
        summary = reader.get_summary()
        assert summary is not None
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        by_topic = {channel.topic: counts.get(channel_id, 0)
                    for channel_id, channel in summary.channels.items()}
        final_state = None
        try:
            # The final state is written last, at close: newest first finds it at once.
            for _, _, message in reader.iter_messages(topics=[TOPIC_ENV_STATE], reverse=True):
                _, final, arrays = codec.decode_env_state(message.data)
                if final:
                    final_state = arrays
                    break
        except _READ_ERRORS as exc:
            raise RecordingFormatError(f"cannot read env states of {path}: {exc}") from exc
    outcome = records.get(OUTCOME_RECORD, {})
    return RecordingInfo(
        path=path,
        meta=meta,
        outcome=outcome.get("outcome") or None,
        failure_reason=outcome.get("failure_reason") or None,
        step_count=by_topic.get(TOPIC_STEP, 0),
        event_count=by_topic.get(TOPIC_EVENT, 0),
        recovery=records.get("tandem.recovery"),
        final_env_state=final_state,
    )


def read_events(path: str | os.PathLike[str], kind: str | None = None) -> list[EpisodeEvent]:
    """The events of a finished recording, in file order, each with the kind it was written
    with; ``kind``: only the events of that kind under any of its names, so that
    ``EventKind.CONTROL`` also finds the ``control_change`` events of older files."""
    path = Path(path)
    _check_finished(path)
    wanted = None if kind is None else event_kind_spellings(kind)
    with _open_reader(path) as reader:
        try:
            events = [codec.decode_event(message.data) for _, _, message in
                      reader.iter_messages(topics=[TOPIC_EVENT], log_time_order=False)]
        except _READ_ERRORS as exc:
            raise RecordingFormatError(f"cannot read events of {path}: {exc}") from exc
    return events if wanted is None else [event for event in events if event.kind in wanted]


def iter_steps(path: str | os.PathLike[str]) -> Generator[StepRecord, None, None]:
    """The steps of a finished recording in order, with their points and env states."""
    path = Path(path)
    _check_finished(path)
    with _open_reader(path) as reader:
        points: dict[int, np.ndarray] = {}
        states: dict[int, dict[str, np.ndarray]] = {}
        try:
            messages = reader.iter_messages(topics=[TOPIC_POINTS, TOPIC_ENV_STATE, TOPIC_STEP],
                                            log_time_order=False)
            for _, channel, message in messages:
                # The writer emits a step's companions before its step message, all with the
                # step index as sequence number (see codec.encode_step).
                if channel.topic == TOPIC_POINTS:
                    points[message.sequence] = codec.decode_points(message.data)
                elif channel.topic == TOPIC_ENV_STATE:
                    _, final, arrays = codec.decode_env_state(message.data)
                    if not final:
                        states[message.sequence] = arrays
                else:
                    yield codec.decode_step(message.data, points.pop(message.sequence, None),
                                            states.pop(message.sequence, None))
        except _READ_ERRORS as exc:
            raise RecordingFormatError(f"cannot read steps of {path}: {exc}") from exc


class StepProvenance(NamedTuple):
    """Who drove one step, and when: what the index's control segments are made of."""

    episode_step: int
    sim_time: float
    wall_time_ns: int
    control_source: str
    trigger: str
    arm_source: str
    hand_source: str
    policy_version: str | None = None
    """The label of the policy version the session ran (None: none, or an older file)."""


def _optional_text(value: object) -> str | None:
    return None if value is None else str(value)


def iter_step_provenance(path: str | os.PathLike[str]) -> Iterator[StepProvenance]:
    """The `StepProvenance` of every step, in order; only the step messages are decoded (no
    points, env states or arrays). A file from before per-part provenance has no part sources:
    both are the step's overall source, as `StepRecord` reads them."""
    path = Path(path)
    _check_finished(path)
    with _open_reader(path) as reader:
        try:
            for _, _, message in reader.iter_messages(topics=[TOPIC_STEP], log_time_order=False):
                step = json.loads(message.data)
                source = str(step["control_source"])
                yield StepProvenance(int(step["episode_step"]), float(step["sim_time"]),
                                     int(step["wall_time_ns"]), source, str(step["trigger"]),
                                     str(step.get("arm_source") or source),
                                     str(step.get("hand_source") or source),
                                     _optional_text(step.get("policy_version")))
        except (*_READ_ERRORS, TypeError, AttributeError) as exc:
            raise RecordingFormatError(f"cannot read the steps of {path}: {exc}") from exc


def read_episode(
    path: str | os.PathLike[str],
) -> tuple[EpisodeMeta, Iterator[StepRecord], list[EpisodeEvent]]:
    """``(meta, steps, events)`` of a finished recording; ``steps`` is a lazy iterator."""
    meta = read_meta(path)
    return meta, iter_steps(path), read_events(path)
