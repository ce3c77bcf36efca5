"""The two kinds of device a simulated operator can hold, speaking their protocol messages.

- :class:`ControllerDevice`: a 6-DoF controller. Holding the grip (> 0.5) is the clutch; the
  analogue trigger closes the robot hand.
- :class:`VRHandDevice`: a tracked bare hand. The wrist pose drives the arm; 21 keypoints of a
  synthetic hand (open -> fist) drive the robot hand through retargeting; having no buttons, it
  engages and releases the clutch with intents (what a headset app maps to a gesture or a menu).

Both stream in the OpenXR convention (``y_up``: +y up, -z forward), as real headsets do.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from clients.session.client import SessionClient
from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.hand_model import SyntheticHand
from protocol import IntentKind
from protocol.rotations import matrix_to_quaternion


class OperatorDevice(ABC):
    """The contract of a simulated device: announce, clutch, and stream one sample."""

    name: ClassVar[str]
    """The CLI's ``--device`` name."""
    kind: ClassVar[str]
    """``DeviceInfo.kind``."""
    neutral_position: ClassVar[tuple[float, float, float]]
    """Comfortable hand position in the tracking frame (standing, hand at waist-chest height)."""
    neutral_rotation: ClassVar[tuple[tuple[float, float, float], ...]]

    tracks_fingers: ClassVar[bool] = False
    """True if the device streams finger poses (the thumb can move on its own)."""
    needs_engage_intent: ClassVar[bool] = False
    """True if the clutch is an intent (re-sent after the server opened it), not a held button."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.engaged = False
        self.grasp_style = "power"
        """How a tracked hand closes: ``power`` (fist) or ``pinch`` (for a parallel gripper)."""

    async def announce(self, client: SessionClient, rate_hz: float, operator: str | None) -> None:
        await client.send_device(self.kind, frame="y_up", model="tandem-sim-operator",
                                 rate_hz=rate_hz, operator=operator)

    @abstractmethod
    async def engage(self, client: SessionClient) -> None:
        """Press the clutch (takes effect with the next sample or intent)."""

    @abstractmethod
    async def release(self, client: SessionClient) -> None:
        """Let go of the clutch."""

    @abstractmethod
    async def send(
        self, client: SessionClient, position: np.ndarray, rotation: np.ndarray, closure: float,
        thumb: float,
    ) -> int | None:
        """Stream one sample: device pose (tracking frame), hand closure in [0, 1] and, for a
        tracked hand, the thumb's own closure (a controller has only the trigger)."""


class ControllerDevice(OperatorDevice):
    name = "controller"
    kind = "controller"
    neutral_position = (0.15, 1.00, -0.30)
    neutral_rotation = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))  # pointing forward

    async def engage(self, client: SessionClient) -> None:
        self.engaged = True

    async def release(self, client: SessionClient) -> None:
        self.engaged = False

    async def send(
        self, client: SessionClient, position: np.ndarray, rotation: np.ndarray, closure: float,
        thumb: float,
    ) -> int | None:
        return await client.send_controller(
            (position, matrix_to_quaternion(rotation)),
            trigger=float(np.clip(closure, 0.0, 1.0)),
            grip=1.0 if self.engaged else 0.0,
        )


class VRHandDevice(OperatorDevice):
    name = "vr"
    kind = "vr_hand"
    tracks_fingers = True
    needs_engage_intent = True
    neutral_position = (0.10, 1.00, -0.30)
    # Palm down, fingers forward. Columns are the wrist axes in the tracking frame: +x (palm
    # normal) = -y_xr (down), +y (thumb side) = -x_xr, +z (fingers) = -z_xr (forward).
    neutral_rotation = ((0.0, -1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, -1.0))

    def __init__(self, rng: np.random.Generator, keypoint_noise_m: float = 0.001) -> None:
        super().__init__(rng)
        if keypoint_noise_m < 0:
            raise SimOperatorError("keypoint noise must be >= 0")
        self.hand = SyntheticHand("right")
        self.keypoint_noise_m = keypoint_noise_m  # hand trackers jitter by about a millimetre

    async def engage(self, client: SessionClient) -> None:
        await client.send_intent(IntentKind.CLUTCH_ENGAGE, source="motion")
        self.engaged = True

    async def release(self, client: SessionClient) -> None:
        await client.send_intent(IntentKind.CLUTCH_RELEASE, source="motion")
        self.engaged = False

    async def send(
        self, client: SessionClient, position: np.ndarray, rotation: np.ndarray, closure: float,
        thumb: float,
    ) -> int | None:
        keypoints = self.hand.keypoints(closure, self.grasp_style, thumb)
        if self.keypoint_noise_m > 0:
            keypoints[1:] += self.rng.normal(0.0, self.keypoint_noise_m, size=(20, 3))
        return await client.send_hand((position, matrix_to_quaternion(rotation)), keypoints,
                                      confidence=1.0, handedness="right")


DEVICES: dict[str, type[OperatorDevice]] = {"controller": ControllerDevice, "vr": VRHandDevice}


def make_device(name: str, rng: np.random.Generator) -> OperatorDevice:
    try:
        return DEVICES[name](rng)
    except KeyError:
        raise SimOperatorError(f"unknown device {name!r}; known: {', '.join(DEVICES)}") from None
