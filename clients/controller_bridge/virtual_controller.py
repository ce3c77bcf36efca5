"""`VirtualController`: motion commands -> the pose, trigger and clutch of a 6-DoF controller.

The server engages its clutch while a controller's ``grip > 0.5`` and then moves the end effector
by the controller's motion since the engage. A device that commands motion rather than tracking
a pose therefore streams a *virtual* pose that it integrates from its rates and nudges.

Automatic clutch (``ControlFrame.clutch is None``): engaged while motion is commanded and for
`ClutchTiming.linger_s` after it stops (so that key auto-repeat and stick jitter do not chatter
the clutch), released after. Each stroke thus starts from wherever the robot really is: a target
that ran into the workspace limit or an obstacle does not keep an offset the operator must undo.
Motion asked on the tick that engages is not integrated: the server anchors the stroke at the
pose of the first engaged sample, and motion before the anchor would be lost anyway.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from clients.controller_bridge.commands import ControlFrame
from protocol.rotations import quaternion_from_rotvec, quaternion_multiply

GRIP_ENGAGED, GRIP_RELEASED = 1.0, 0.0


@dataclass(frozen=True)
class ClutchTiming:
    linger_s: float = 0.4
    """How long the automatic clutch stays engaged after the last commanded motion."""


@dataclass(frozen=True)
class ControllerSample:
    """What is streamed for one tick (in the device's ``z_up`` tracking frame)."""

    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    trigger: float
    grip: float
    buttons: tuple[str, ...]

    @property
    def clutch_engaged(self) -> bool:
        return self.grip > 0.5


@dataclass
class VirtualController:
    timing: ClutchTiming = field(default_factory=ClutchTiming)
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    quaternion: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    trigger: float = 0.0
    engaged: bool = False
    _last_motion_t: float | None = None

    def update(self, frame: ControlFrame, dt: float, now: float) -> ControllerSample:
        """Apply one tick of input (``dt`` seconds long, ending at ``now``)."""
        if dt < 0:
            raise ValueError(f"dt must be >= 0, got {dt}")
        was_engaged = self.engaged
        moving = frame.commands_motion
        if moving:
            self._last_motion_t = now
        if frame.clutch is not None:
            self.engaged = frame.clutch
        elif moving:
            self.engaged = True
        elif self.engaged and (self._last_motion_t is None
                               or now - self._last_motion_t > self.timing.linger_s):
            self.engaged = False
        if was_engaged and self.engaged and moving:
            self._integrate(frame, dt)
        if frame.trigger is not None:
            self.trigger = float(frame.trigger)
        self.trigger = float(np.clip(self.trigger + frame.trigger_step, 0.0, 1.0))
        return ControllerSample(
            position=(float(self.position[0]), float(self.position[1]), float(self.position[2])),
            quaternion=tuple(float(v) for v in self.quaternion),  # type: ignore[arg-type]
            trigger=self.trigger,
            grip=GRIP_ENGAGED if self.engaged else GRIP_RELEASED,
            buttons=frame.buttons,
        )

    def _integrate(self, frame: ControlFrame, dt: float) -> None:
        translation = np.asarray(frame.linear) * dt + np.asarray(frame.step_linear)
        rotation = np.asarray(frame.angular) * dt + np.asarray(frame.step_angular)
        self.position = self.position + translation
        # Rates are about the base (world) axes, so the increment multiplies from the left.
        self.quaternion = quaternion_multiply(quaternion_from_rotvec(rotation), self.quaternion)
        self.quaternion /= np.linalg.norm(self.quaternion)
