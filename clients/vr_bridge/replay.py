"""Replay a recording at its original timing (or ``speed`` times it).

Each message is due at ``start + (t - t_first) / speed`` on the replaying machine's monotonic
clock. Deadlines are absolute, so a late message never delays the ones after it; a message more
than `ReplayOptions.max_lateness_s` late is still sent (a stream's later samples carry the
motion) but counted, so a replay that could not keep its timing says so.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass

from clients.vr_bridge.recording import HandRecording
from clients.vr_bridge.sender import Send


@dataclass(frozen=True)
class ReplayOptions:
    speed: float = 1.0
    loops: int = 1
    """How many times to play the recording (each loop restarts its timeline)."""
    max_lateness_s: float = 0.05


@dataclass
class ReplayStats:
    sent: int = 0
    dropped: int = 0
    late: int = 0
    max_lateness_s: float = 0.0
    duration_s: float = 0.0


async def replay(
    recording: HandRecording,
    send: Send,
    options: ReplayOptions | None = None,
    *,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], Awaitable[None]] = asyncio.sleep,
    should_stop: Callable[[], bool] = lambda: False,
) -> ReplayStats:
    options = options or ReplayOptions()
    if options.speed <= 0 or options.loops < 1:
        raise ValueError("speed must be > 0 and loops >= 1")
    stats = ReplayStats()
    start = clock()
    messages = recording.messages
    for _ in range(options.loops):
        if not messages:
            break
        loop_start = clock()
        t0 = messages[0].t
        for message in messages:
            if should_stop():
                stats.duration_s = clock() - start
                return stats
            due = loop_start + (message.t - t0) / options.speed
            wait = due - clock()
            if wait > 0:
                await sleep(wait)
            lateness = clock() - due
            stats.max_lateness_s = max(stats.max_lateness_s, lateness)
            if lateness > options.max_lateness_s:
                stats.late += 1
            if await send(message):
                stats.sent += 1
            else:
                stats.dropped += 1
    stats.duration_s = clock() - start
    return stats
