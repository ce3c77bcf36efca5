"""A SpaceMouse under spacenavd: a device another program grabbed is refused with what to do,
and the cap is read through spacenavd's socket instead (protocol 0 frames, as spacenavd's
proto_unix.c writes them, from a daemon stand-in on a real UNIX socket)."""

from __future__ import annotations

import errno
import socket
import struct
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from clients.controller_bridge.cli import pick_device
from clients.controller_bridge.errors import DeviceUnavailable
from clients.controller_bridge.spacemouse import (
    DEVICE_TO_BASE,
    EvdevSpaceMouse,
    SpaceMouseMapping,
    SpaceMouseState,
    grabbed_by_another,
)
from clients.controller_bridge.spacenavd import (
    FRAME,
    SPNAV_TO_DEVICE,
    SpacenavdSpaceMouse,
    decode_frames,
)
from protocol import IntentKind


def motion(x: int, y: int, z: int, rx: int, ry: int, rz: int, period_ms: int = 8) -> bytes:
    return FRAME.pack(0, x, y, z, rx, ry, rz, period_ms)


def button(number: int, pressed: bool) -> bytes:
    return FRAME.pack(1 if pressed else 2, number, int(pressed), 0, 0, 0, 0, 0)


class Daemon:
    """spacenavd's side of its socket: accepts one client and writes the frames it is given."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.server.bind(str(path))
        self.server.listen(1)
        self.client: socket.socket | None = None
        self._accepted = threading.Event()
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        try:
            self.client, _ = self.server.accept()
        except OSError:
            return  # closed before anyone connected
        self._accepted.set()

    def send(self, data: bytes) -> None:
        assert self._accepted.wait(5), "the bridge never connected"
        assert self.client is not None
        self.client.sendall(data)

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        self.server.close()


@pytest.fixture
def daemon(tmp_path: Path) -> Iterator[Daemon]:
    running = Daemon(tmp_path / "spnav.sock")
    yield running
    running.close()


def _settled(device: SpacenavdSpaceMouse, daemon: Daemon, data: bytes) -> SpaceMouseState:
    daemon.send(data)
    for _ in range(200):  # until the bytes crossed the socket
        state = device.read_state()
        if device.last_event_at is not None and not device._pending:
            return state
        threading.Event().wait(0.005)
    raise AssertionError("no event arrived")


def test_frames_decode_whole_and_keep_a_partial_one() -> None:
    data = motion(1, 2, 3, 4, 5, 6) + button(0, True)
    frames, rest = decode_frames(data + data[:10])
    assert frames == [(0, 1, 2, 3, 4, 5, 6, 8), (1, 0, 1, 0, 0, 0, 0, 0)]
    assert rest == data[:10] and FRAME.size == 32 == struct.calcsize("8i")


def test_spacenavds_default_axis_remap_is_undone() -> None:
    # What spacenavd's process_input sends for a device reading with its default config: the
    # device's axis i goes out on map[i], negated where invert[map[i]] is set.
    axis_map, invert = (0, 2, 1, 3, 5, 4), (0, 1, 1, 0, 1, 1)
    device = np.array([10.0, 20.0, 30.0, 40.0, 50.0, 60.0])
    sent = np.zeros(6)
    for i, value in enumerate(device):
        sent[axis_map[i]] = -value if invert[axis_map[i]] else value
    assert sent.tolist() == [10.0, -30.0, -20.0, 40.0, -60.0, -50.0]
    np.testing.assert_allclose(SPNAV_TO_DEVICE @ sent, device)
    assert abs(np.linalg.det(SPNAV_TO_DEVICE)) == pytest.approx(1.0)


def test_the_cap_is_read_through_spacenavds_socket(daemon: Daemon) -> None:
    device = SpacenavdSpaceMouse(str(daemon.path),
                                 SpaceMouseMapping(max_linear=0.2, dead_zone=0.0))
    device.open()
    try:
        # The cap pushed away from the operator: the device reads -350 on Y, which spacenavd
        # sends as +350 on its Z (swap-yz, Z inverted).
        state = _settled(device, daemon, motion(0, 0, 350, 0, 0, 0))
        assert state.raw == (0.0, -350.0, 0.0, 0.0, 0.0, 0.0)
        frame = device.poll()
        assert frame.linear == pytest.approx((0.2, 0.0, 0.0))  # forward: robot +x
        np.testing.assert_allclose(DEVICE_TO_BASE @ [0, -1, 0], [1, 0, 0])
        # Held values stay until the next event; letting go sends zeros.
        assert device.poll().linear == pytest.approx((0.2, 0.0, 0.0))
        _settled(device, daemon, motion(0, 0, 0, 0, 0, 0))
        assert not device.poll().commands_motion
        # Button 0 toggles the hand, button 1 asks for a grasp; a frame split across reads.
        press = button(0, True)
        daemon.send(press[:7])
        assert device.poll().trigger is None
        _settled(device, daemon, press[7:])
        assert device.poll().trigger == 1.0  # the press closes the hand
        assert device.poll().trigger is None  # held: no second toggle
        _settled(device, daemon, button(0, False) + button(1, True))
        assert device.poll().intents == (IntentKind.REQUEST_GRASP,)
    finally:
        device.close()


def test_a_daemon_that_goes_away_is_an_error_not_silence(daemon: Daemon) -> None:
    device = SpacenavdSpaceMouse(str(daemon.path))
    device.open()
    try:
        _settled(device, daemon, motion(0, 0, 0, 0, 0, 0))
        assert daemon.client is not None
        daemon.client.close()
        with pytest.raises(DeviceUnavailable, match="spacenavd closed the connection"):
            for _ in range(200):
                device.read_state()
                threading.Event().wait(0.005)
    finally:
        device.close()


def test_no_daemon_says_so(tmp_path: Path) -> None:
    with pytest.raises(DeviceUnavailable, match="spacenavd is not running"):
        SpacenavdSpaceMouse(str(tmp_path / "none.sock")).open()
    stale = tmp_path / "stale.sock"
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(str(stale))
    listener.close()  # the file stays, nobody listens: a daemon that died
    with pytest.raises(DeviceUnavailable, match="cannot connect to spacenavd"):
        SpacenavdSpaceMouse(str(stale)).open()


class GrabbedDevice:
    """The calls the reader makes on a python-evdev ``InputDevice`` (2.0.0) whose device
    another process grabbed: its ``grab()`` is ``ioctl(EVIOCGRAB)``, which the kernel answers
    with EBUSY, raised by python-evdev as ``OSError`` (``PyErr_SetFromErrno``)."""

    name = "3Dconnexion SpaceMouse Compact"
    path = "/dev/input/event7"

    def __init__(self, grabbed: bool) -> None:
        self.grabbed, self.closed = grabbed, False
        self.calls: list[str] = []

    def grab(self) -> None:
        self.calls.append("grab")
        if self.grabbed:
            raise OSError(errno.EBUSY, "Device or resource busy")

    def ungrab(self) -> None:
        self.calls.append("ungrab")

    def close(self) -> None:
        self.closed = True


def test_a_device_spacenavd_grabbed_is_refused_with_what_to_do() -> None:
    taken = GrabbedDevice(grabbed=True)
    assert grabbed_by_another(taken)
    reader = EvdevSpaceMouse(spnav_socket="/run/spnav.sock")
    with pytest.raises(DeviceUnavailable) as refused:
        reader.use(taken, relative=True)
    message = str(refused.value)
    assert "SpaceMouse Compact at /dev/input/event7 is grabbed by another program" in message
    assert "spacenavd" in message and "grab = false" in message and "/run/spnav.sock" in message
    assert taken.closed
    free = GrabbedDevice(grabbed=False)
    reader.use(free, relative=True)  # grabbed for an instant only, to find out
    assert free.calls == ["grab", "ungrab"] and not free.closed


def test_the_bridge_prefers_spacenavd_when_it_runs(daemon: Daemon,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    import clients.controller_bridge.cli as cli

    monkeypatch.setitem(cli.CANDIDATES, "spacemouse", (
        lambda: SpacenavdSpaceMouse(str(daemon.path)), EvdevSpaceMouse))
    device = pick_device("spacemouse")
    try:
        assert isinstance(device, SpacenavdSpaceMouse) and device.model == "spacenavd"
    finally:
        device.close()


def test_a_device_that_cannot_be_probed_is_an_error_that_names_it() -> None:
    class Unprobeable(GrabbedDevice):
        def grab(self) -> None:
            raise OSError(errno.ENODEV, "No such device")  # unplugged between open and grab

    device = Unprobeable(grabbed=False)
    with pytest.raises(DeviceUnavailable, match="cannot use /dev/input/event7: .*No such device"):
        EvdevSpaceMouse().use(device, relative=True)
    assert device.closed
