"""``EpisodeRecorder``: writes one episode to MCAP beside the control loop, crash-safely.

Why it is built this way:

- The control loop must never wait on disk. ``write`` only appends the step to a bounded
  in-memory queue and returns; a background thread encodes (JSON + zstd) and writes. When the
  queue holds ``max_pending`` steps the new step is *dropped and counted* instead of growing
  memory: the count is in the summary and, as a ``recorder.dropped_steps`` event, in the file.
- The ``mcap`` writer keeps a 1 MiB chunk in memory and never fsyncs, so with its defaults a
  ``kill -9`` loses the whole episode. Here the thread closes the chunk every
  ``flush_interval_s`` (``Writer.flush``) and fsyncs the file, so a kill loses at most the steps
  of the last interval plus those still queued. Every chunk carries a CRC, so recovery can tell
  a torn tail from good data.
- The file is written as ``<name>.mcap.partial`` and renamed to ``<name>.mcap`` only after the
  summary and footer are durable. A ``.partial`` left behind therefore always means "cut short";
  :func:`storage.recording.recovery.recover_interrupted` turns it into a valid MCAP file.
"""

from __future__ import annotations

import json
import os
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

import numpy as np
from mcap.writer import CompressionType, Writer

from protocol.vocabulary import EpisodeOutcome
from storage.recording import codec
from storage.recording.durable import fsync_directory, partial_path, publish
from storage.recording.errors import (
    InvalidRecordError,
    RecorderClosedError,
    RecorderFailedError,
    RecordingError,
)
from storage.recording.schemas import (
    CHANNELS,
    LIBRARY,
    META_FORMAT,
    META_RECORD,
    OUTCOME_RECORD,
    PROFILE,
    TOPIC_ENV_STATE,
    TOPIC_EVENT,
    schema_bytes,
)
from storage.recording.step import (
    OUTCOMES,
    EpisodeEvent,
    EpisodeMeta,
    StepRecord,
    is_valid_event_kind,
)

#: Seconds between chunk flush + fsync: the most a ``kill -9`` loses beyond the queue.
DEFAULT_FLUSH_INTERVAL_S = 0.25
#: Steps the queue holds before new ones are dropped (about 2.5 s at 100 Hz, ~5 MiB with points).
DEFAULT_MAX_PENDING = 256
#: Events are rare and matter more than one step, so they have their own, larger bound.
DEFAULT_MAX_PENDING_EVENTS = 4096
#: Upper bound of one chunk; with the flush interval chunks rarely get near it.
DEFAULT_CHUNK_SIZE = 1024 * 1024

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}


@dataclass(frozen=True)
class RecordingSummary:
    """What ``close`` reports about the finished recording."""

    path: Path
    episode_id: str
    outcome: EpisodeOutcome
    steps_written: int
    steps_dropped: int
    events_written: int
    events_dropped: int
    first_step: int | None
    last_step: int | None
    bytes_written: int
    duration_s: float
    flushes: int


class _Final:
    """Queue item: the env state after the last action (the state of step ``episode_step``)."""

    __slots__ = ("episode_step", "state")

    def __init__(self, state: dict[str, np.ndarray], episode_step: int) -> None:
        self.state = state
        self.episode_step = episode_step


class EpisodeRecorder:
    """Records one episode to ``path`` (an ``.mcap`` file that must not exist yet).

    ``write`` and ``event`` never block on I/O and are safe to call from one producer thread;
    ``close`` waits for the writer and publishes the file. Use as a context manager to be sure
    the file is closed (``aborted`` if the block raised).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        meta: EpisodeMeta,
        *,
        flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
        max_pending: int = DEFAULT_MAX_PENDING,
        max_pending_events: int = DEFAULT_MAX_PENDING_EVENTS,
        compression: str = "zstd",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        fsync: bool = True,
    ) -> None:
        if not isinstance(meta, EpisodeMeta):
            raise InvalidRecordError(f"meta must be an EpisodeMeta, got {type(meta).__name__}")
        if not flush_interval_s > 0:
            raise InvalidRecordError(f"flush_interval_s must be > 0, got {flush_interval_s}")
        if max_pending < 1 or max_pending_events < 1:
            raise InvalidRecordError("max_pending and max_pending_events must be >= 1")
        if compression not in _COMPRESSION:
            raise InvalidRecordError(f"compression must be one of {sorted(_COMPRESSION)}")
        self._path = Path(path)
        if self._path.suffix != ".mcap":
            raise InvalidRecordError(f"recording path must end in .mcap, got {self._path}")
        self._partial = partial_path(self._path)
        if self._path.exists():
            raise RecordingError(f"refusing to overwrite existing recording {self._path}")
        self._meta = meta
        self._flush_interval_s = flush_interval_s
        self._max_pending = max_pending
        self._max_pending_events = max_pending_events
        self._fsync = fsync

        self._lock = threading.Lock()
        self._wakeup = threading.Event()
        self._items: deque[StepRecord | EpisodeEvent | _Final] = deque()
        self._pending_steps = 0
        self._pending_events = 0
        self._closing = False
        self._closed = False
        self._error: BaseException | None = None
        self._last_step_submitted = -1
        self._steps_dropped = 0
        self._events_dropped = 0
        # Written only by the writer thread; read after join.
        self._steps_written = 0
        self._events_written = 0
        self._first_step: int | None = None
        self._last_step: int | None = None
        self._flushes = 0
        self._reported_drops = 0
        self._started = time.monotonic()

        try:
            # Stays open across calls until close(): no context manager can span that.
            self._file = open(self._partial, "xb")  # noqa: SIM115
        except FileExistsError:
            raise RecordingError(
                f"{self._partial} exists: another recorder owns it, or it awaits recovery"
            ) from None
        except OSError as exc:
            raise RecordingError(f"cannot create {self._partial}: {exc}") from exc
        try:
            self._writer = Writer(self._file, chunk_size=chunk_size,
                                  compression=_COMPRESSION[compression])
            self._writer.start(profile=PROFILE, library=LIBRARY)
            self._channel_ids = self._register_channels()
            self._writer.add_metadata(META_RECORD, _meta_record(meta))
            self._durable_flush()
            fsync_directory(self._path.parent)
        except BaseException:
            self._file.close()
            raise
        self._thread = threading.Thread(target=self._run, name=f"recorder-{meta.episode_id}",
                                        daemon=True)
        self._thread.start()

    # ----------------------------------------------------------------- producer side
    @property
    def path(self) -> Path:
        """Where the finished recording will be."""
        return self._path

    @property
    def partial_path(self) -> Path:
        """Where the recording lives while it is written."""
        return self._partial

    @property
    def steps_dropped(self) -> int:
        """Steps refused so far because the queue was full."""
        return self._steps_dropped

    @property
    def pending_steps(self) -> int:
        """Steps queued but not yet encoded (at most ``max_pending``)."""
        return self._pending_steps

    @property
    def max_pending(self) -> int:
        return self._max_pending

    @property
    def closed(self) -> bool:
        return self._closed

    def write(self, step: StepRecord) -> bool:
        """Queue ``step``; False (and counted) if the queue is full. Never waits on disk."""
        if not isinstance(step, StepRecord):
            raise InvalidRecordError(f"write takes a StepRecord, got {type(step).__name__}")
        with self._lock:
            self._check_open()
            if step.episode_step <= self._last_step_submitted:
                raise InvalidRecordError(
                    f"episode_step {step.episode_step} is not after {self._last_step_submitted}"
                )
            self._last_step_submitted = step.episode_step
            if self._pending_steps >= self._max_pending:
                self._steps_dropped += 1
                return False
            self._pending_steps += 1
            self._items.append(step)
        self._wakeup.set()
        return True

    def event(self, kind: str, step: int, payload: dict[str, Any] | None = None) -> bool:
        """Queue an event at ``step`` (a control change, takeover, failure...)."""
        if not is_valid_event_kind(kind):
            raise InvalidRecordError(f"event kind must be a short lower-case identifier: {kind!r}")
        if isinstance(step, bool) or not isinstance(step, int) or step < 0:
            raise InvalidRecordError(f"event step must be an int >= 0, got {step!r}")
        if payload is not None and not isinstance(payload, dict):
            raise InvalidRecordError("event payload must be a dict")
        try:
            # Events are rare: checking here keeps a bad payload from failing the writer.
            json.dumps(payload)
        except (TypeError, ValueError) as exc:
            raise InvalidRecordError(f"event payload is not JSON-able: {exc}") from exc
        item = EpisodeEvent(kind=kind, episode_step=step, wall_time_ns=time.time_ns(),
                            payload=dict(payload or {}))
        with self._lock:
            self._check_open()
            if self._pending_events >= self._max_pending_events:
                self._events_dropped += 1
                return False
            self._pending_events += 1
            self._items.append(item)
        self._wakeup.set()
        return True

    def close(
        self,
        outcome: EpisodeOutcome | str,
        *,
        final_env_state: dict[str, np.ndarray] | None = None,
        failure_reason: str | None = None,
    ) -> RecordingSummary:
        """Drain the queue, write the outcome and summary, fsync, publish ``path``.

        ``final_env_state`` is the state after the last action (replay needs T+1 states).
        If the writer has failed this raises :class:`RecorderFailedError` and leaves the
        ``.partial`` file for :func:`recover_interrupted`.
        """
        # ``interrupted``: nobody decided the episode's outcome (its server vanished); recovery
        # writes the same word into a file a crash left unfinished.
        if outcome not in OUTCOMES:
            raise InvalidRecordError(
                f"outcome must be one of {', '.join(sorted(OUTCOMES))}; got {outcome!r}"
            )
        outcome = EpisodeOutcome(outcome)
        if final_env_state is not None and (not isinstance(final_env_state, dict)
                                            or not final_env_state):
            raise InvalidRecordError("final_env_state must be a non-empty dict or None")
        with self._lock:
            if self._closed or self._closing:
                raise RecorderClosedError(f"recorder of {self._path} is already closed")
            if final_env_state is not None:
                self._items.append(_Final(final_env_state, self._last_step_submitted + 1))
            self._closing = True
        self._wakeup.set()
        self._thread.join()
        self._closed = True
        if self._error is not None:
            self._file.close()
            raise RecorderFailedError(
                f"recording {self._partial} failed; it will be recovered on restart"
            ) from self._error
        try:
            self._writer.add_metadata(OUTCOME_RECORD, {
                "outcome": outcome.value,
                "failure_reason": failure_reason or "",
                "steps_written": str(self._steps_written),
                "steps_dropped": str(self._steps_dropped),
                "events_written": str(self._events_written),
                "events_dropped": str(self._events_dropped),
                "has_final_env_state": str(final_env_state is not None).lower(),
            })
            self._writer.finish()
            self._file.flush()
            if self._fsync:
                os.fsync(self._file.fileno())
            size = self._file.tell()
        except OSError as exc:
            self._file.close()
            raise RecorderFailedError(f"could not finish {self._partial}") from exc
        self._file.close()
        publish(self._partial, self._path)
        return RecordingSummary(
            path=self._path, episode_id=self._meta.episode_id, outcome=outcome,
            steps_written=self._steps_written, steps_dropped=self._steps_dropped,
            events_written=self._events_written, events_dropped=self._events_dropped,
            first_step=self._first_step, last_step=self._last_step, bytes_written=size,
            duration_s=time.monotonic() - self._started, flushes=self._flushes,
        )

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc_info: object) -> None:
        if not self._closed and not self._closing:
            self.close(EpisodeOutcome.ABORTED)

    def _check_open(self) -> None:
        if self._closed or self._closing:
            raise RecorderClosedError(f"recorder of {self._path} is closed")
        if self._error is not None:
            raise RecorderFailedError(f"recording {self._partial} failed") from self._error

    # ----------------------------------------------------------------- writer thread
    def _register_channels(self) -> dict[str, int]:
        schema_ids: dict[str, int] = {}
        channel_ids: dict[str, int] = {}
        for spec in CHANNELS:
            if spec.schema not in schema_ids:
                schema_ids[spec.schema] = self._writer.register_schema(
                    name=spec.schema, encoding="jsonschema", data=schema_bytes(spec.schema))
            channel_ids[spec.topic] = self._writer.register_channel(
                topic=spec.topic, message_encoding="json", schema_id=schema_ids[spec.schema])
        return channel_ids

    def _durable_flush(self) -> None:
        self._writer.flush()
        if self._fsync:
            os.fsync(self._file.fileno())
        self._flushes += 1

    def _run(self) -> None:
        try:
            self._loop()
        except BaseException as exc:  # noqa: BLE001 - reported to the producer via write/close
            self._error = exc

    def _loop(self) -> None:
        next_flush = time.monotonic() + self._flush_interval_s
        dirty = False
        while True:
            self._wakeup.wait(max(0.0, next_flush - time.monotonic()))
            with self._lock:
                self._wakeup.clear()
                batch, self._items = self._items, deque()
                closing = self._closing
            steps = events = 0
            for item in batch:
                if isinstance(item, StepRecord):
                    self._write_step(item)
                    steps += 1
                elif isinstance(item, EpisodeEvent):
                    self._write_event(item)
                    events += 1
                else:
                    self._write_final(item)
                dirty = True
            with self._lock:
                self._pending_steps -= steps
                self._pending_events -= events
                dropped = self._steps_dropped
            if dropped > self._reported_drops:
                self._write_event(EpisodeEvent(
                    kind="recorder.dropped_steps",
                    episode_step=max(self._last_step or 0, 0),
                    wall_time_ns=time.time_ns(),
                    payload={"dropped_total": dropped,
                             "dropped_since_last": dropped - self._reported_drops}))
                self._reported_drops = dropped
                dirty = True
            now = time.monotonic()
            if now >= next_flush or closing:
                if dirty:
                    self._durable_flush()
                    dirty = False
                next_flush = now + self._flush_interval_s
            if closing:
                with self._lock:
                    if not self._items:
                        return

    def _add(self, topic: str, log_time: int, data: bytes, sequence: int) -> None:
        self._writer.add_message(channel_id=self._channel_ids[topic], log_time=log_time,
                                 data=data, publish_time=log_time, sequence=sequence)

    def _write_step(self, step: StepRecord) -> None:
        try:
            messages = codec.encode_step(step)
        except (TypeError, ValueError) as exc:
            # E.g. an operator_input that is not JSON-able: lose this step, not the episode.
            with self._lock:
                self._steps_dropped += 1
                self._reported_drops += 1
            self._write_event(EpisodeEvent(
                kind="recorder.unencodable_step", episode_step=step.episode_step,
                wall_time_ns=time.time_ns(), payload={"error": str(exc)}))
            return
        for topic, data in messages:
            self._add(topic, step.wall_time_ns, data, step.episode_step)
        self._steps_written += 1
        if self._first_step is None:
            self._first_step = step.episode_step
        self._last_step = step.episode_step

    def _write_event(self, event: EpisodeEvent) -> None:
        self._add(TOPIC_EVENT, event.wall_time_ns, codec.encode_event(event), event.episode_step)
        self._events_written += 1

    def _write_final(self, final: _Final) -> None:
        self._add(TOPIC_ENV_STATE, time.time_ns(),
                  codec.encode_env_state(final.episode_step, final.state, final=True),
                  final.episode_step)


def _meta_record(meta: EpisodeMeta) -> dict[str, str]:
    """MCAP metadata is str -> str: the canonical JSON plus a few fields to read at a glance."""
    return {
        "format": META_FORMAT,
        "json": json.dumps(meta.to_dict(), separators=(",", ":")),
        "episode_id": meta.episode_id,
        "session_id": meta.session_id,
        "task": meta.task,
        "robot": meta.robot,
        "mode": meta.mode,
        "seed": "" if meta.seed is None else str(meta.seed),
    }
