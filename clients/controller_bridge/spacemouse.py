"""3Dconnexion SpaceMouse: the cap's 6 axes command velocities; its buttons close the hand and
request a grasp.

Axes. The kernel reports the cap's deflection on six axes (``REL_X..REL_RZ``, or ``ABS_*`` on
some models), about ±350 at full deflection, in the device's frame: +X right, +Y towards the
operator, +Z down (3Dconnexion's HID convention). In robot base axes (``z_up``):
forward = -Y, left = -X, up = -Z, and the same proper rotation for the three twist axes. A
calibration's ``offsets["axis_signs"]`` (six ±1) flips axes for models that differ, and
``offsets["bias"]`` (six raw values) is the cap's rest reading, measured once with
`measure_rest_bias` and stored, instead of re-averaged at every start.

Buttons: left = close/open the hand (toggle), right = request grasp.

Readers: python-evdev (`EvdevSpaceMouse`; Linux, ``pip install
'tandem-controller-bridge[spacemouse]'``), imported only when the device is opened, which needs
read access to ``/dev/input/event*`` and a device no other program has grabbed; or spacenavd's
socket (`clients.controller_bridge.spacenavd`), which is the way in while spacenavd runs, since
spacenavd grabs the device by default. A grabbed device is detected at open and said so.
"""

from __future__ import annotations

import errno
import time
from abc import abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from clients.controller_bridge.commands import ControlFrame, dead_zone
from clients.controller_bridge.device import InputDevice
from clients.controller_bridge.errors import CalibrationError, DeviceUnavailable
from protocol import IntentKind

FULL_SCALE = 350.0
SPACEMOUSE_NAME_HINTS = ("3dconnexion", "spacemouse", "spacenavigator", "space navigator",
                         "spacepilot", "spaceexplorer", "spaceball")
# Device axes -> base axes: base_x = -dev_y, base_y = -dev_x, base_z = -dev_z (det +1).
DEVICE_TO_BASE = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
_REL_CODES = range(6)  # REL_X, REL_Y, REL_Z, REL_RX, REL_RY, REL_RZ (also ABS_X..ABS_RZ)
_BUTTON_CODES = {256: "left", 257: "right"}  # BTN_0, BTN_1
SPNAV_SOCKET = "/var/run/spnav.sock"
"""Where spacenavd listens for its clients (its compiled-in default)."""
EV_KEY, EV_REL, EV_ABS = 1, 2, 3  # linux/input-event-codes.h (what evdev.ecodes holds)
STALE_AXIS_S = 0.1
"""A relative axis that reported nothing for this long reads as released (the kernel repeats
REL events only while the cap is deflected)."""


@dataclass(frozen=True)
class SpaceMouseState:
    raw: tuple[float, float, float, float, float, float] = (0.0,) * 6
    buttons: frozenset[str] = frozenset()


def measure_rest_bias(readings: Sequence[Sequence[float]]) -> list[float]:
    """The cap's rest reading: the median of raw readings taken with nobody touching it."""
    values = np.asarray(readings, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] != 6 or len(values) < 5:
        raise CalibrationError("rest bias needs at least 5 readings of 6 axes")
    if np.ptp(values, axis=0).max() > 0.2 * FULL_SCALE:
        raise CalibrationError("the cap moved while measuring its rest bias; let go of it")
    return [float(v) for v in np.median(values, axis=0)]


@dataclass
class SpaceMouseMapping:
    max_linear: float = 0.2
    max_angular: float = 1.0
    dead_zone: float = 0.06
    bias: tuple[float, ...] = (0.0,) * 6
    axis_signs: tuple[float, ...] = (1.0,) * 6
    _held: frozenset[str] = field(default=frozenset(), repr=False)
    _closed: bool = field(default=False, repr=False)

    @classmethod
    def from_offsets(cls, offsets: dict[str, Any]) -> SpaceMouseMapping:
        mapping = cls()
        if "bias" in offsets:
            mapping.bias = tuple(float(v) for v in offsets["bias"])
        if "axis_signs" in offsets:
            mapping.axis_signs = tuple(float(v) for v in offsets["axis_signs"])
        if len(mapping.bias) != 6 or len(mapping.axis_signs) != 6:
            raise CalibrationError("spacemouse bias and axis_signs need six values each")
        return mapping

    def frame_for(self, state: SpaceMouseState) -> ControlFrame:
        raw = (np.asarray(state.raw, dtype=np.float64) - np.asarray(self.bias)) \
            * np.asarray(self.axis_signs) / FULL_SCALE
        shaped = np.array([dead_zone(float(np.clip(v, -1.0, 1.0)), self.dead_zone) for v in raw])
        linear = DEVICE_TO_BASE @ shaped[:3] * self.max_linear
        angular = DEVICE_TO_BASE @ shaped[3:] * self.max_angular
        pressed = state.buttons - self._held
        self._held = state.buttons
        trigger = None
        if "left" in pressed:
            self._closed = not self._closed
            trigger = 1.0 if self._closed else 0.0
        intents = (IntentKind.REQUEST_GRASP,) if "right" in pressed else ()
        return ControlFrame(linear=tuple(float(v) for v in linear),  # type: ignore[arg-type]
                            angular=tuple(float(v) for v in angular),  # type: ignore[arg-type]
                            trigger=trigger, intents=intents, buttons=tuple(sorted(state.buttons)))


def is_spacemouse(name: str) -> bool:
    lowered = name.lower()
    return any(hint in lowered for hint in SPACEMOUSE_NAME_HINTS)


class SpaceMouseDevice(InputDevice):
    """What every SpaceMouse reader shares: raw cap readings (`read_state`) through one
    `SpaceMouseMapping`."""

    kind = "spacemouse"

    def __init__(self, mapping: SpaceMouseMapping | None = None) -> None:
        self.mapping = mapping or SpaceMouseMapping()

    @abstractmethod
    def read_state(self) -> SpaceMouseState:
        """The cap's six axes in the device's HID convention, and the buttons held."""

    def poll(self) -> ControlFrame:
        return self.mapping.frame_for(self.read_state())

    def help(self) -> str:
        return ("push/pull/lift the cap to move, twist/tilt it to rotate; left button: close/"
                "open the hand; right button: request grasp")


def grabbed_by_another(device: Any) -> bool:
    """Whether another program holds an exclusive grab (``EVIOCGRAB``) on an evdev device:
    then this process can open it but will never receive an event. Probed by grabbing it
    ourselves (the kernel answers EBUSY to a second grab) and letting go at once."""
    try:
        device.grab()
    except OSError as exc:
        if exc.errno == errno.EBUSY:
            return True
        raise
    device.ungrab()
    return False


GRABBED_HINT = ("is grabbed by another program, so no events would arrive here. spacenavd grabs "
                "it by default: with spacenavd running the bridge reads it through spacenavd's "
                "socket (is it at {socket}?), or set 'grab = false' in /etc/spnavrc and restart "
                "spacenavd, or stop spacenavd")


class EvdevSpaceMouse(SpaceMouseDevice):
    def __init__(self, path: str | None = None, mapping: SpaceMouseMapping | None = None,
                 *, spnav_socket: str = SPNAV_SOCKET) -> None:
        super().__init__(mapping)
        self.path = path
        self.spnav_socket = spnav_socket
        self._device: Any = None
        self._values = [0.0] * 6
        self._updated = [0.0] * 6
        self._relative = True
        self._buttons: set[str] = set()

    @property
    def model(self) -> str:
        return "" if self._device is None else str(self._device.name)

    def open(self) -> None:
        try:
            import evdev
        except ImportError:
            raise DeviceUnavailable("spacemouse: python-evdev is not installed "
                                    "(pip install 'tandem-controller-bridge[spacemouse]')"
                                    ) from None
        paths = [self.path] if self.path else list(evdev.list_devices())
        for path in paths:
            try:
                device = evdev.InputDevice(path)
            except OSError:
                continue
            if self.path or is_spacemouse(device.name):
                self.use(device, evdev.ecodes.EV_REL in device.capabilities())
                return
            device.close()
        raise DeviceUnavailable(f"spacemouse: no 3Dconnexion device among {len(paths)} readable "
                                "input device(s) (check permissions on /dev/input/event*)")

    def use(self, device: Any, relative: bool) -> None:
        """Read `device` (an opened ``evdev.InputDevice``), unless another program grabbed it."""
        try:
            grabbed = grabbed_by_another(device)
        except OSError as exc:
            device.close()
            raise DeviceUnavailable(f"spacemouse: cannot use {device.path}: {exc}") from None
        if grabbed:
            name, path = device.name, device.path
            device.close()
            raise DeviceUnavailable(f"spacemouse: {name} at {path} "
                                    + GRABBED_HINT.format(socket=self.spnav_socket))
        self._device = device
        self._relative = relative

    def read_state(self) -> SpaceMouseState:
        if self._device is None:
            raise DeviceUnavailable("spacemouse: not opened")
        now = time.monotonic()
        try:
            for event in self._device.read():
                if event.type in (EV_REL, EV_ABS) and event.code in _REL_CODES:
                    self._values[event.code] = float(event.value)
                    self._updated[event.code] = now
                elif event.type == EV_KEY and event.code in _BUTTON_CODES:
                    name = _BUTTON_CODES[event.code]
                    (self._buttons.add if event.value else self._buttons.discard)(name)
        except BlockingIOError:
            pass
        if self._relative:
            for axis in _REL_CODES:
                if now - self._updated[axis] > STALE_AXIS_S:
                    self._values[axis] = 0.0
        return SpaceMouseState(raw=tuple(self._values), buttons=frozenset(self._buttons))  # type: ignore[arg-type]

    def close(self) -> None:
        if self._device is not None:
            self._device.close()
            self._device = None
