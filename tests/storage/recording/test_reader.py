"""Reading a recording's events by kind: the current name finds the legacy one too."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from protocol.vocabulary import EpisodeOutcome, EventKind
from storage.recording import EpisodeRecorder, read_events, read_recording_info
from storage.recording.synthetic import synthetic_meta, synthetic_step


def _record_with_events(path: Path, events: list[tuple[str, int]]) -> None:
    recorder = EpisodeRecorder(path, synthetic_meta())
    rng = np.random.default_rng(0)
    for i in range(6):
        assert recorder.write(synthetic_step(i, rng))
    for kind, step in events:
        recorder.event(kind, step, {"source": "human", "trigger": "manual"})
    summary = recorder.close(EpisodeOutcome.SUCCEEDED)
    assert summary.outcome is EpisodeOutcome.SUCCEEDED


def test_control_events_of_an_older_recording_read_as_control(tmp_path: Path) -> None:
    # Recordings called the control event control_change before the wire's name was adopted.
    path = tmp_path / "old.mcap"
    _record_with_events(path, [("control_change", 1), ("intent", 2), ("control_change", 4)])
    assert [e.kind for e in read_events(path)] == ["control_change", "intent", "control_change"]
    for kind in (EventKind.CONTROL, "control_change"):
        assert [e.episode_step for e in read_events(path, kind=kind)] == [1, 4]
    assert [e.episode_step for e in read_events(path, kind=EventKind.INTENT)] == [2]
    assert read_events(path, kind="takeover") == []
    assert read_recording_info(path).outcome == EpisodeOutcome.SUCCEEDED


def test_a_recording_with_both_names_reads_as_one_kind(tmp_path: Path) -> None:
    path = tmp_path / "mixed.mcap"
    _record_with_events(path, [("control_change", 1), (EventKind.CONTROL, 3)])
    assert [e.kind for e in read_events(path)] == ["control_change", "control"]
    assert [e.episode_step for e in read_events(path, kind=EventKind.CONTROL)] == [1, 3]
