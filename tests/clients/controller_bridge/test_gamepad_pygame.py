"""The gamepad reader and ``tandem-controller-bridge inspect`` against the real pygame and SDL,
with a virtual PlayStation-ids pad attached to pygame's own SDL (no pad is plugged in here)."""

from __future__ import annotations

import io
from collections.abc import Iterator

import pytest

from clients.controller_bridge.gamepad import PygameGamepad
from clients.controller_bridge.inspect_gamepad import run_inspect
from protocol import IntentKind
from tests.clients.controller_bridge.sdl_virtual_pad import VirtualPad


@pytest.fixture
def pad() -> Iterator[VirtualPad]:
    virtual = VirtualPad("Wireless Controller", 0x054C, 0x05C4)
    try:
        yield virtual
    finally:
        virtual.detach()


def _opened(pad: VirtualPad) -> PygameGamepad:
    device = PygameGamepad(index=pad.index)
    device.open()
    return device


def test_the_reader_takes_sdls_mapping_of_the_pad(pad: VirtualPad) -> None:
    device = _opened(pad)
    try:
        assert device.model == "Wireless Controller"
        assert device.guid[8:12] == "4c05" and device.guid[16:20] == "c405"  # Sony's USB ids
        assert device.layout is not None and device.layout.origin == "SDL mapping database"
        # SDL maps a virtual pad in its own order: a = button 0, right trigger = axis 5.
        pad.set(axes={1: -1.0, 2: 0.0, 3: 0.0, 4: -1.0, 5: 1.0}, buttons={0: True})
        frame = device.poll()
        assert frame.linear[0] > 0.1  # left stick pushed away: forward
        assert frame.trigger == pytest.approx(1.0, abs=0.01)
        assert frame.intents == (IntentKind.REQUEST_GRASP,)
    finally:
        device.close()


def test_calibration_overrides_reach_the_live_reader(pad: VirtualPad) -> None:
    device = _opened(pad)
    try:
        # A user whose pad has A and Y the other way round swaps them in the calibration.
        device.configure({"buttons": {"a": 3, "y": 0}, "dead_zone": 0.3})
        pad.set(axes={4: -1.0, 5: -1.0}, buttons={0: True})
        assert device.poll().intents == (IntentKind.MARK_SUCCESS,)
        pad.set(buttons={0: False, 3: True})
        assert device.poll().intents == (IntentKind.REQUEST_GRASP,)
        assert device.mapping.dead_zone == 0.3
    finally:
        device.close()


def test_inspect_shows_live_axes_buttons_and_what_the_bridge_reads(pad: VirtualPad) -> None:
    device = _opened(pad)
    out = io.StringIO()
    presses = iter([{}, {0: True}, {0: False, 11: True}])

    def step(_: float) -> None:  # between readings, the operator presses something
        pad.set(buttons=next(presses, {}), axes={4: -1.0, 5: 0.5})

    try:
        shown = run_inspect(device, out=out, duration_s=0.5, rate_hz=20,
                            sleep=step)
    finally:
        device.close()
    text = out.getvalue()
    assert shown >= 3
    assert "gamepad #" in text and "'Wireless Controller'" in text and "USB 054c:05c4" in text
    assert "layout  sdl:Wireless Controller (SDL mapping database)" in text
    assert "pressed: 0" in text and "held: a" in text and "intents: request_grasp" in text
    assert "5:+0.50" in text and "right_trigger +0.75" in text  # raw axis, and as a trigger


def test_inspect_without_a_pad_says_so(capsys: pytest.CaptureFixture[str]) -> None:
    from clients.controller_bridge.cli import main

    assert main(["inspect", "--index", "7", "--duration", "0.1"]) == 1
    err = capsys.readouterr().err
    assert "tandem-controller-bridge inspect: gamepad:" in err
    assert "none at index 7" in err or "pygame is not installed" in err


def test_a_pads_layout_override_is_saved_and_reused_through_the_server(
        pad: VirtualPad, tandem_server: str) -> None:
    import asyncio

    from clients.controller_bridge.cli import build_parser, calibrated, configure

    def session(*extra: str) -> PygameGamepad:
        args = build_parser().parse_args(["--server", tandem_server, "--operator", "ada",
                                          "--device", "gamepad", *extra])
        device = _opened(pad)
        configure(device, asyncio.run(calibrated(args, device)))
        return device

    first = session("--map", "a=b3", "--map", "y=b0")
    first.close()
    again = session()  # next start, no --map: the saved calibration brings the override back
    try:
        assert again.layout is not None and again.layout.controls["a"].text() == "b3"
        assert "calibration overrides" in again.layout.origin
        pad.set(axes={4: -1.0, 5: -1.0}, buttons={3: True})
        assert again.poll().intents == (IntentKind.REQUEST_GRASP,)
    finally:
        again.close()


def test_list_devices_names_each_pad_with_its_layout(pad: VirtualPad) -> None:
    from clients.controller_bridge.discovery import find_gamepads

    findings = [f for f in find_gamepads() if f.detail.startswith(f"#{pad.index}:")]
    assert len(findings) == 1 and findings[0].found
    assert findings[0].detail == (f"#{pad.index}: Wireless Controller (layout sdl:Wireless "
                                  "Controller: SDL mapping database)")
