"""The JSONL recording format: round trip, and clear errors for files that break it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from clients.vr_bridge.errors import RecordingFormatError
from clients.vr_bridge.recording import (
    RecordingHeader,
    RecordingWriter,
    parse_recording,
    read_recording,
)
from protocol import ControllerInput, HandInput, Intent, IntentKind, Pose

KEYPOINTS = [[0.01 * i, 0.0, 0.02 * i] for i in range(21)]


def _hand(seq: int, t: float, x: float = 0.0) -> HandInput:
    return HandInput(seq=seq, t=t, wrist=Pose(p=[x, 1.0, -0.3]), keypoints=KEYPOINTS)


def test_written_recordings_read_back_identically(tmp_path: Path) -> None:
    path = tmp_path / "hands.jsonl"
    header = RecordingHeader(device={"kind": "vr_hand", "model": "test", "rate_hz": 50.0},
                             source="synthetic")
    messages = [Intent(seq=1, t=10.0, intent=IntentKind.CLUTCH_ENGAGE, source="motion"),
                _hand(2, 10.0), _hand(3, 10.02, 0.01),
                ControllerInput(seq=4, t=10.04, pose=Pose(p=[0, 1, 0]), grip=1.0)]
    with RecordingWriter(path, header) as writer:
        for message in messages:
            writer.write(message)
    assert writer.count == 4
    recording = read_recording(path)
    assert recording.header.device["model"] == "test" and recording.header.source == "synthetic"
    assert list(recording.messages) == messages
    assert recording.duration_s == pytest.approx(0.04)
    first_line = json.loads(path.read_text().splitlines()[0])
    assert first_line["format"] == "tandem-hand-recording" and first_line["version"] == 1


def _lines(*body: str) -> list[str]:
    header = json.dumps({"format": "tandem-hand-recording", "version": 1, "frame": "y_up"})
    return [header, *body]


@pytest.mark.parametrize(("lines", "match"), [
    ([], "empty"),
    (['{"format": "something-else"}'], "header"),
    (['{"format": "tandem-hand-recording", "version": 9}'], "version"),
    (_lines('{"type": "hand", "seq": 1}'), ":2:"),
    (_lines('{"type": "ping", "seq": 1, "t": 0}'), "ping messages are not recorded"),
    (_lines(_hand(1, 5.0).model_dump_json(), _hand(2, 4.0).model_dump_json()), "backwards"),
    (_lines("not json"), ":2:"),
])
def test_broken_files_say_what_and_where(lines: list[str], match: str) -> None:
    with pytest.raises(RecordingFormatError, match=match):
        parse_recording(lines, "x.jsonl")


def test_unreadable_path(tmp_path: Path) -> None:
    with pytest.raises(RecordingFormatError, match="cannot read"):
        read_recording(tmp_path / "missing.jsonl")
