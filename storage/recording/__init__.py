"""Crash-safe MCAP recordings of episodes: write beside the control loop, read, recover.

- :class:`EpisodeRecorder` writes ``StepRecord``s and events to ``<episode>.mcap``.
- :func:`read_episode` streams a recording back; :func:`read_recording_info` tells how it ended.
- :func:`recover_interrupted` turns recordings cut short by a crash into valid files.
"""

from storage.recording.errors import (
    InvalidRecordError,
    RecorderClosedError,
    RecorderFailedError,
    RecordingError,
    RecordingFormatError,
)
from storage.recording.reader import (
    RecordingInfo,
    iter_steps,
    read_episode,
    read_events,
    read_meta,
    read_recording_info,
)
from storage.recording.recorder import EpisodeRecorder, RecordingSummary
from storage.recording.recovery import RecoveredRecording, recover_file, recover_interrupted
from storage.recording.step import (
    CONTROL_SOURCES,
    OUTCOMES,
    EpisodeEvent,
    EpisodeMeta,
    StepRecord,
    is_intervention,
)

__all__ = [
    "CONTROL_SOURCES",
    "OUTCOMES",
    "EpisodeEvent",
    "EpisodeMeta",
    "EpisodeRecorder",
    "InvalidRecordError",
    "RecorderClosedError",
    "RecorderFailedError",
    "RecordingError",
    "RecordingFormatError",
    "RecordingInfo",
    "RecordingSummary",
    "RecoveredRecording",
    "StepRecord",
    "is_intervention",
    "iter_steps",
    "read_episode",
    "read_events",
    "read_meta",
    "read_recording_info",
    "recover_file",
    "recover_interrupted",
]
