"""What a device asks for in one tick, whatever the device: `ControlFrame`.

Keyboards, gamepads and SpaceMice do not track a pose; they command motion. Every device mapping
turns its raw events into a `ControlFrame`, and `VirtualController` integrates frames into the
6-DoF pose, trigger and clutch of a controller that is then streamed as `ControllerInput`.

Frame convention: ``z_up`` (robotics: +x forward, +y left, +z up, metres and radians), announced
to the server in ``device.frame``; its alignment for ``z_up`` is the identity, so "forward"
moves the end effector along the robot base's +x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocol import IntentKind

ZERO3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ControlFrame:
    """One tick of device input.

    - ``linear`` (m/s) and ``angular`` (rad/s, axis-angle rate about base axes): continuous rates
      (sticks, SpaceMouse caps), integrated over the tick.
    - ``step_linear`` (m) and ``step_angular`` (rad): discrete nudges (a key tap), applied once.
    - ``trigger``: the gripper/hand closure to hold from now on (0 open .. 1 closed), or
      ``None`` to keep it; ``trigger_step`` nudges it.
    - ``clutch``: ``True`` holds the clutch, ``False`` forces it open, ``None`` lets the
      controller engage it automatically while motion is commanded (see `VirtualController`).
    - ``intents``: edge-triggered requests (one per press), sent reliably.
    - ``quit``: the operator asked to stop the bridge.
    """

    linear: tuple[float, float, float] = ZERO3
    angular: tuple[float, float, float] = ZERO3
    step_linear: tuple[float, float, float] = ZERO3
    step_angular: tuple[float, float, float] = ZERO3
    trigger: float | None = None
    trigger_step: float = 0.0
    clutch: bool | None = None
    intents: tuple[IntentKind, ...] = ()
    buttons: tuple[str, ...] = ()
    quit: bool = False

    @property
    def commands_motion(self) -> bool:
        return any(np.any(np.asarray(v) != 0.0) for v in
                   (self.linear, self.angular, self.step_linear, self.step_angular))


def merge_frames(frames: list[ControlFrame]) -> ControlFrame:
    """Several frames of one tick (e.g. every key pressed since the last tick) as one."""
    if not frames:
        return ControlFrame()
    total = {name: np.zeros(3) for name in ("linear", "angular", "step_linear", "step_angular")}
    trigger: float | None = None
    trigger_step = 0.0
    clutch: bool | None = None
    intents: list[IntentKind] = []
    buttons: list[str] = []
    for frame in frames:
        for name in total:
            total[name] += np.asarray(getattr(frame, name), dtype=np.float64)
        trigger = frame.trigger if frame.trigger is not None else trigger
        trigger_step += frame.trigger_step
        clutch = frame.clutch if frame.clutch is not None else clutch
        intents.extend(frame.intents)
        buttons.extend(b for b in frame.buttons if b not in buttons)
    as3 = {name: (float(v[0]), float(v[1]), float(v[2])) for name, v in total.items()}
    return ControlFrame(**as3, trigger=trigger, trigger_step=trigger_step, clutch=clutch,
                        intents=tuple(intents), buttons=tuple(buttons),
                        quit=any(f.quit for f in frames))


def dead_zone(value: float, threshold: float) -> float:
    """``value`` in [-1, 1] with ``|value| <= threshold`` read as 0 and the rest rescaled so the
    output rises from 0 at the threshold to 1 at full deflection (no jump at the edge)."""
    magnitude = abs(value)
    if magnitude <= threshold:
        return 0.0
    return float(np.sign(value) * min(1.0, (magnitude - threshold) / (1.0 - threshold)))
