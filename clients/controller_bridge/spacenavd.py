"""A SpaceMouse read through spacenavd, the Linux daemon that grabs it.

spacenavd (https://spacenav.sourceforge.net) opens the SpaceMouse's event device and, by
default (``grab = true`` in ``/etc/spnavrc``), takes an exclusive ``EVIOCGRAB`` on it: any other
reader can open the device but receives no events. Its clients talk to it on a UNIX socket,
``/var/run/spnav.sock`` (`SPNAV_SOCKET`). This reader speaks the socket's original protocol
(version 0, which every spacenavd speaks; a client that sends nothing stays on it), as
spacenavd's ``proto_unix.c`` writes it: every event is 8 native ``int``s (32 bytes),

    [0 motion, x, y, z, rx, ry, rz, period_ms]      (values hold until the next motion event;
                                                     all zero when the cap is let go)
    [1 press | 2 release, button number, ...]

Axes: spacenavd re-maps the device's axes before sending (its default config swaps Y and Z
and inverts Y, Z, RY, RZ: ``def_axmap``/``def_axinv`` in its ``cfgfile.c``), so the reader
undoes that default (`SPNAV_TO_DEVICE`) and hands the same device-axis readings to
`SpaceMouseMapping` as the evdev reader does. A spnavrc that changes ``swap-yz`` or the
inversions changes what arrives: correct it with the calibration's ``offsets["axis_signs"]``.
Values are scaled by spacenavd's ``sensitivity`` (default 1, the device's own range).
"""

from __future__ import annotations

import os
import socket
import struct
import time

import numpy as np

from clients.controller_bridge.errors import DeviceUnavailable
from clients.controller_bridge.spacemouse import (
    SPNAV_SOCKET,
    SpaceMouseDevice,
    SpaceMouseMapping,
    SpaceMouseState,
)

__all__ = ["SPNAV_SOCKET", "SpacenavdSpaceMouse", "decode_frames"]
FRAME = struct.Struct("=8i")
UEV_MOTION, UEV_PRESS, UEV_RELEASE = 0, 1, 2
BUTTONS = {0: "left", 1: "right"}
# out[map[i]] = (-1 if inv[map[i]] else 1) * device[i], with spacenavd's defaults
# map = (0, 2, 1, 3, 5, 4), inv = (0, 1, 1, 0, 1, 1); so device = SPNAV_TO_DEVICE @ out.
_AXIS_MAP = (0, 2, 1, 3, 5, 4)
_AXIS_INVERT = (False, True, True, False, True, True)
SPNAV_TO_DEVICE = np.zeros((6, 6))
for _device_axis, _out_axis in enumerate(_AXIS_MAP):
    SPNAV_TO_DEVICE[_device_axis, _out_axis] = -1.0 if _AXIS_INVERT[_out_axis] else 1.0


def decode_frames(buffer: bytes) -> tuple[list[tuple[int, ...]], bytes]:
    """Whole 32-byte event frames in `buffer`, and the bytes of an incomplete one left over."""
    whole = len(buffer) - len(buffer) % FRAME.size
    frames = [FRAME.unpack_from(buffer, offset) for offset in range(0, whole, FRAME.size)]
    return frames, buffer[whole:]


class SpacenavdSpaceMouse(SpaceMouseDevice):
    """A SpaceMouse through spacenavd's UNIX socket (protocol 0)."""

    def __init__(self, path: str = SPNAV_SOCKET, mapping: SpaceMouseMapping | None = None
                 ) -> None:
        super().__init__(mapping)
        self.path = path
        self._socket: socket.socket | None = None
        self._pending = b""
        self._values = [0.0] * 6
        self._buttons: set[str] = set()
        self.last_event_at: float | None = None

    @property
    def model(self) -> str:
        # Protocol 0 has no device query; the calibration is kept for "via spacenavd".
        return "spacenavd"

    def open(self) -> None:
        if not os.path.exists(self.path):
            raise DeviceUnavailable(f"spacemouse: spacenavd is not running (no socket at "
                                    f"{self.path})")
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            sock.connect(self.path)
        except OSError as exc:
            sock.close()
            raise DeviceUnavailable(f"spacemouse: cannot connect to spacenavd at {self.path} "
                                    f"({exc.strerror or exc}): is spacenavd running?") from None
        sock.setblocking(False)
        self._socket = sock

    def _receive(self) -> bytes:
        assert self._socket is not None
        chunks = []
        while True:
            try:
                data = self._socket.recv(4096)
            except BlockingIOError:
                break
            except OSError as exc:
                raise DeviceUnavailable(f"spacemouse: spacenavd connection failed: {exc}"
                                        ) from None
            if not data:
                raise DeviceUnavailable("spacemouse: spacenavd closed the connection "
                                        "(daemon stopped or restarted?)")
            chunks.append(data)
        return b"".join(chunks)

    def read_state(self) -> SpaceMouseState:
        if self._socket is None:
            raise DeviceUnavailable("spacemouse: not opened")
        frames, self._pending = decode_frames(self._pending + self._receive())
        for kind, *data in frames:
            if kind == UEV_MOTION:
                device_axes = SPNAV_TO_DEVICE @ np.asarray(data[:6], dtype=np.float64)
                self._values = [float(v) for v in device_axes]
            elif kind in (UEV_PRESS, UEV_RELEASE) and data[0] in BUTTONS:
                name = BUTTONS[data[0]]
                (self._buttons.add if kind == UEV_PRESS else self._buttons.discard)(name)
            else:
                continue  # device and config notices (protocol 1 only)
            self.last_event_at = time.monotonic()
        return SpaceMouseState(raw=tuple(self._values),  # type: ignore[arg-type]
                               buttons=frozenset(self._buttons))

    def close(self) -> None:
        if self._socket is not None:
            self._socket.close()
            self._socket = None
