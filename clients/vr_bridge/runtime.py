"""Streaming a live hand source (a Vision Pro) to a session, latest-wins.

Each tick takes the source's *latest* frame (avp_stream keeps only that one; older frames are
worthless to the robot) and sends it if it is new; the other hand's pinch drives the clutch
intents. A hand the source reports untracked (confidence 0) is sent on every tick, so the server
keeps hearing "tracking lost" instead of going quiet into stale input. A sample is stamped with
the bridge's monotonic clock when it is read, which is the ``t`` the server echoes back for the
round-trip figure.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from clients.controller_bridge.calibration import PoseCalibration
from clients.vr_bridge.avp import PinchClutch
from clients.vr_bridge.hand_sample import HandSample
from clients.vr_bridge.sender import Send, hand_message, intent_message


class HandSource(Protocol):
    model: str

    def open(self) -> None: ...
    def read(self) -> tuple[HandSample, float | None] | None: ...
    def close(self) -> None: ...


@dataclass
class StreamStats:
    ticks: int = 0
    sent: int = 0
    repeated: int = 0
    """Ticks on which the source had no new frame (nothing was sent)."""
    intents: int = 0
    duration_s: float = 0.0


async def stream_hands(
    source: HandSource,
    send: Send,
    *,
    rate_hz: float = 60.0,
    calibration: PoseCalibration | None = None,
    clutch: PinchClutch | None = None,
    max_duration_s: float | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    clock: Callable[[], float] = time.monotonic,
) -> StreamStats:
    calibration = calibration or PoseCalibration()
    clutch = clutch or PinchClutch()
    stats = StreamStats()
    period = 1.0 / rate_hz
    start = next_tick = clock()
    previous: HandSample | None = None
    seq = 0
    while not should_stop():
        now = clock()
        if max_duration_s is not None and now - start >= max_duration_s:
            break
        frame = source.read()
        stats.ticks += 1
        if frame is not None:
            sample, other_pinch = frame
            intent = clutch.update(other_pinch)
            if intent is not None:
                seq += 1
                await send(intent_message(intent, seq=seq, t=now))
                stats.intents += 1
            if sample == previous and sample.confidence > 0.0:
                stats.repeated += 1
            else:
                previous = sample
                seq += 1
                if await send(hand_message(sample.calibrated(calibration), seq=seq, t=now)):
                    stats.sent += 1
        next_tick += period
        delay = next_tick - clock()
        if delay < -period:
            next_tick = clock()
        await asyncio.sleep(max(0.0, delay))
    stats.duration_s = clock() - start
    return stats
