"""``tandem-controller-bridge inspect``: a gamepad's live axes, buttons and hats, the layout the
bridge picked for it (and from where), and what the bridge makes of them, so a user can check a
new pad, and find the indices for a calibration override, before driving a robot with it.

    tandem-controller-bridge inspect [--index 0] [--duration 30] [--rate 10]

On a terminal the block is redrawn in place; otherwise a block is printed whenever a reading
changes (so the output of a scripted run is a log of what was pressed). Ctrl-C stops it.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from typing import TextIO

from clients.controller_bridge.commands import ControlFrame
from clients.controller_bridge.errors import ControllerBridgeError
from clients.controller_bridge.gamepad import (
    GamepadMapping,
    GamepadState,
    PygameGamepad,
    RawReading,
)
from clients.controller_bridge.gamepad_layouts import AXIS_NAMES, GamepadLayout, guid_usb_ids


def render(device: PygameGamepad, layout: GamepadLayout, raw: RawReading,
           state: GamepadState, frame: ControlFrame) -> list[str]:
    """The lines shown for one reading."""
    axes, buttons, hats = raw
    ids = guid_usb_ids(device.guid)
    usb = f"  USB {ids[0]:04x}:{ids[1]:04x}" if ids else ""
    pressed = [str(i) for i, held in enumerate(buttons) if held]
    named = "  ".join(f"{name} {state.axis(name):+.2f}" for name in AXIS_NAMES
                      if name in state.axes)
    intents = ", ".join(intent.value for intent in frame.intents) or "-"
    return [
        f"gamepad #{device.index} {device.model!r}  GUID {device.guid}{usb}",
        f"layout  {layout.name} ({layout.origin})",
        "axes    " + ("  ".join(f"{i}:{v:+.2f}" for i, v in enumerate(axes)) or "none"),
        f"buttons {len(buttons)}, pressed: {' '.join(pressed) or '-'}",
        "hats    " + ("  ".join(f"{i}:{tuple(h)}" for i, h in enumerate(hats)) or "none"),
        f"reads   {named}  held: {' '.join(sorted(state.buttons)) or '-'}",
        "bridge  move " + " ".join(f"{v:+.2f}" for v in frame.linear) + " m/s  turn "
        + " ".join(f"{v:+.2f}" for v in frame.angular) + " rad/s  hand "
        + ("-" if frame.trigger is None else f"{frame.trigger:.2f}") + f"  intents: {intents}",
    ]


def run_inspect(device: PygameGamepad, *, out: TextIO, duration_s: float | None = None,
                rate_hz: float = 10.0, clock: Callable[[], float] = time.monotonic,
                sleep: Callable[[float], None] = time.sleep) -> int:
    """Show the opened `device` until `duration_s` (or Ctrl-C); returns how many blocks were
    shown."""
    mapping = GamepadMapping(dead_zone=device.mapping.dead_zone)
    live = out.isatty()
    start = clock()
    shown = 0
    previous: list[str] | None = None
    while duration_s is None or clock() - start < duration_s:
        raw = device.read_raw()
        assert device.layout is not None  # set by open()
        state = GamepadState(*device.layout.read(*raw))
        lines = render(device, device.layout, raw, state, mapping.frame_for(state))
        if lines != previous:
            if live and previous is not None:
                out.write(f"\x1b[{len(previous)}F\x1b[J")  # back to the block's first line
            out.write("\n".join(lines) + "\n")
            out.flush()
            previous, shown = lines, shown + 1
        sleep(1.0 / rate_hz)
    return shown


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tandem-controller-bridge inspect",
        description="Show a gamepad's live axes, buttons and hats, the layout picked for it and "
                    "what the bridge reads from them.")
    parser.add_argument("--index", type=int, default=0, help="which joystick (default 0)")
    parser.add_argument("--duration", type=float, default=None, help="stop after N seconds")
    parser.add_argument("--rate", type=float, default=10.0, help="readings per second")
    return parser


def inspect_main(argv: Sequence[str], out: TextIO | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.rate <= 0 or args.index < 0:
        build_parser().error("--rate must be positive and --index >= 0")
    out = out or sys.stdout
    device = PygameGamepad(index=args.index)
    try:
        device.open()
        run_inspect(device, out=out, duration_s=args.duration, rate_hz=args.rate)
    except ControllerBridgeError as exc:
        print(f"tandem-controller-bridge inspect: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    finally:
        device.close()
    return 0
