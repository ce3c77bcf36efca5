"""The hand-tracking recording format: JSON Lines of protocol messages with their source times.

A recording is a UTF-8 text file, one JSON object per line::

    {"format": "tandem-hand-recording", "version": 1, "frame": "y_up",
     "device": {"kind": "vr_hand", "model": "apple-vision-pro", "handedness": "right",
                "rate_hz": 60.0}, "created": "2026-12-13T14:00:00+00:00", "source": "avp"}
    {"type": "hand", "seq": 1, "t": 12.016, "wrist": {...}, "keypoints": [[...] x 21], ...}
    {"type": "intent", "seq": 2, "t": 12.020, "intent": "clutch_engage", "source": "motion"}
    ...

Line 1 is the header; every later line is one operator->server message exactly as the protocol
defines it (``hand``, ``controller`` or ``intent``; see ``protocol/messages.py``), validated by
`protocol.decode`. ``t`` is the recording source's clock in seconds: only differences matter, and
replay reproduces them (scaled by ``--speed``). ``seq`` is the source's and is not replayed (the
replaying connection numbers its own messages). Lines must be in non-decreasing ``t``.

Any source can record: `RecordingWriter` takes the messages a bridge sends, whatever produced
them (a Vision Pro, a replay, a synthetic hand); the browser page saves the same format.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Self, TextIO

import protocol
from clients.vr_bridge.errors import RecordingFormatError
from protocol import ControllerInput, HandInput, Intent

FORMAT_NAME = "tandem-hand-recording"
FORMAT_VERSION = 1
RecordedMessage = HandInput | ControllerInput | Intent
_RECORDABLE = (HandInput, ControllerInput, Intent)


@dataclass(frozen=True)
class RecordingHeader:
    frame: str = "y_up"
    device: dict[str, Any] = field(default_factory=lambda: {"kind": "vr_hand"})
    source: str = "unknown"
    created: str = field(default_factory=lambda: datetime.now(UTC).isoformat())

    def to_json(self) -> dict[str, Any]:
        return {"format": FORMAT_NAME, "version": FORMAT_VERSION, "frame": self.frame,
                "device": self.device, "created": self.created, "source": self.source}

    @classmethod
    def from_json(cls, data: Any) -> RecordingHeader:
        if not isinstance(data, dict) or data.get("format") != FORMAT_NAME:
            raise RecordingFormatError(f"line 1 is not a {FORMAT_NAME} header")
        if data.get("version") != FORMAT_VERSION:
            raise RecordingFormatError(
                f"recording version {data.get('version')!r}; this bridge reads {FORMAT_VERSION}")
        frame = data.get("frame", "y_up")
        if frame not in ("y_up", "z_up"):
            raise RecordingFormatError(f"unknown frame {frame!r}")
        device = data.get("device") or {}
        if not isinstance(device, dict):
            raise RecordingFormatError("header 'device' must be an object")
        return cls(frame=frame, device=device, source=str(data.get("source", "unknown")),
                   created=str(data.get("created", "")))


@dataclass(frozen=True)
class HandRecording:
    header: RecordingHeader
    messages: tuple[RecordedMessage, ...]

    @property
    def duration_s(self) -> float:
        return self.messages[-1].t - self.messages[0].t if self.messages else 0.0


def read_recording(path: str | Path) -> HandRecording:
    """Parse and validate a recording file (every line, before anything is replayed)."""
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordingFormatError(f"cannot read {path}: {exc}") from None
    return parse_recording(lines, str(path))


def parse_recording(lines: Iterable[str], name: str = "recording") -> HandRecording:
    iterator = iter(enumerate(lines, start=1))
    header: RecordingHeader | None = None
    messages: list[RecordedMessage] = []
    for number, line in iterator:
        if not line.strip():
            continue
        if header is None:
            try:
                header = RecordingHeader.from_json(json.loads(line))
            except json.JSONDecodeError:
                raise RecordingFormatError(f"{name}:{number}: header is not JSON") from None
            continue
        try:
            message = protocol.decode(line, expect="client")
        except protocol.ProtocolError as exc:
            raise RecordingFormatError(f"{name}:{number}: {exc}") from None
        if not isinstance(message, _RECORDABLE):
            raise RecordingFormatError(f"{name}:{number}: {message.type} messages are not "
                                       "recorded (hand, controller or intent only)")
        if messages and message.t < messages[-1].t:
            raise RecordingFormatError(f"{name}:{number}: t goes backwards "
                                       f"({message.t} after {messages[-1].t})")
        messages.append(message)
    if header is None:
        raise RecordingFormatError(f"{name}: empty file (no header)")
    return HandRecording(header, tuple(messages))


class RecordingWriter:
    """Appends messages to a recording file, one line each, flushed per line so a crash keeps
    everything up to the last sample."""

    def __init__(self, path: str | Path, header: RecordingHeader) -> None:
        self.path = Path(path)
        self._file: TextIO | None = self.path.open("w", encoding="utf-8")
        self._file.write(json.dumps(header.to_json()) + "\n")
        self._file.flush()
        self.count = 0

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def write(self, message: RecordedMessage) -> None:
        if self._file is None:
            raise RecordingFormatError("recording is closed")
        if not isinstance(message, _RECORDABLE):
            raise RecordingFormatError(f"cannot record a {type(message).__name__}")
        self._file.write(protocol.encode_json(message) + "\n")
        self._file.flush()
        self.count += 1

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
