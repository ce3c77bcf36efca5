"""The bridge loop: poll the device at a fixed rate, stream the virtual controller, send intents.

Latest-wins like the rest of Tandem: each tick reads everything the device produced since the
previous tick as one frame and sends one sample; nothing queues up behind a slow network (the
session client drops stream samples while it reconnects, and sends intents after it has).
Ticks are scheduled on absolute deadlines, so a late tick does not push every later one back.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from clients.controller_bridge.calibration import PoseCalibration
from clients.controller_bridge.device import InputDevice
from clients.controller_bridge.virtual_controller import ClutchTiming, VirtualController
from clients.session import SessionClient
from protocol import State

DEVICE_FRAME = "z_up"


@dataclass(frozen=True)
class BridgeOptions:
    rate_hz: float = 30.0
    """Samples per second streamed to the server."""
    operator: str | None = None
    max_duration_s: float | None = None
    """Stop after this long (``None``: until the operator quits or the session ends)."""
    status_interval_s: float = 0.5
    clutch: ClutchTiming = field(default_factory=ClutchTiming)


@dataclass
class BridgeStats:
    ticks: int = 0
    samples_sent: int = 0
    samples_dropped: int = 0
    intents_sent: int = 0
    duration_s: float = 0.0


def status_line(state: State | None, client: SessionClient) -> str:
    """Who controls the robot, the clutch, and the latency the operator feels."""
    if state is None:
        return "waiting for the first state..."
    recent = client.stats.input_rtt.values()[-30:]
    latency = f"{sorted(recent)[len(recent) // 2] * 1000:5.1f} ms" if recent else "   -- ms"
    return (f"episode {state.episode} step {state.step:5d}  control {state.control.source.value}"
            f" ({state.control.trigger})  clutch {'on ' if state.clutch else 'off'}  "
            f"input->state {latency}")


async def run_controller_bridge(
    client: SessionClient,
    device: InputDevice,
    calibration: PoseCalibration | None = None,
    options: BridgeOptions | None = None,
    *,
    status: Callable[[str], None] | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> BridgeStats:
    """Stream `device` on the connected `client` until quit, the time limit, or the session ends.

    The device must be open; the caller closes it (and the client).
    """
    options = options or BridgeOptions()
    calibration = calibration or PoseCalibration()
    controller = VirtualController(timing=options.clutch)
    await client.send_device(device.kind, frame=DEVICE_FRAME, model=device.model,
                             rate_hz=options.rate_hz, operator=options.operator)
    stats = BridgeStats()
    period = 1.0 / options.rate_hz
    start = last = clock()
    next_tick = start
    next_status = start
    while not client.closed:
        now = clock()
        if options.max_duration_s is not None and now - start >= options.max_duration_s:
            break
        frame = device.poll()
        sample = controller.update(frame, now - last, now)
        last = now
        position, quaternion = calibration.apply(sample.position, sample.quaternion)
        seq = await client.send_controller((position, quaternion), trigger=sample.trigger,
                                           grip=sample.grip, buttons=sample.buttons)
        stats.ticks += 1
        if seq is None:
            stats.samples_dropped += 1
        else:
            stats.samples_sent += 1
        for intent in frame.intents:
            await client.send_intent(intent, source="button")
            stats.intents_sent += 1
        if frame.quit:
            break
        if status is not None and now >= next_status:
            status(status_line(client.state, client))
            next_status = now + options.status_interval_s
        next_tick += period
        delay = next_tick - clock()
        if delay < -period:
            next_tick = clock()  # fell behind by more than a tick: do not try to catch up
        await asyncio.sleep(max(0.0, delay))
    stats.duration_s = clock() - start
    return stats
