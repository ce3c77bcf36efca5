"""``tandem-controller-bridge``: stream a keyboard, gamepad or SpaceMouse to a Tandem session.

    tandem-controller-bridge --list-devices
    tandem-controller-bridge inspect [--index 0]     # a gamepad's live axes and buttons
    tandem-controller-bridge --device gamepad --operator alice --map right_trigger=a4
    tandem-controller-bridge --device keyboard --task pick_place --operator alice
    tandem-controller-bridge --device spacemouse --session ID --token T --operator alice --calibrate

Exit status: 0 after a normal stop (q, the session ended, --duration); 1 on a connection or
device error; 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import sys
import time
from collections.abc import Callable, Sequence

from clients.controller_bridge.calibration import CalibrationStore, DeviceKey, PoseCalibration
from clients.controller_bridge.device import InputDevice
from clients.controller_bridge.discovery import discover, report
from clients.controller_bridge.errors import CalibrationError, DeviceUnavailable
from clients.controller_bridge.gamepad import PygameGamepad
from clients.controller_bridge.gamepad_layouts import merged_offsets, overrides_from_pairs
from clients.controller_bridge.inspect_gamepad import inspect_main
from clients.controller_bridge.joining import add_session_arguments, joined_session
from clients.controller_bridge.keyboard import KeyboardDevice
from clients.controller_bridge.runtime import BridgeOptions, run_controller_bridge
from clients.controller_bridge.spacemouse import (
    EvdevSpaceMouse,
    SpaceMouseDevice,
    SpaceMouseMapping,
    measure_rest_bias,
)
from clients.controller_bridge.spacenavd import SpacenavdSpaceMouse
from clients.session.errors import ClientError

REST_BIAS_SAMPLES = 60


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tandem-controller-bridge",
        description="Stream a 6-DoF controller (keyboard, gamepad, SpaceMouse) to a Tandem "
                    "session as controller input.",
        epilog="'tandem-controller-bridge inspect --help': show a gamepad's live axes and "
               "buttons and the layout picked for it.")
    parser.add_argument("--list-devices", action="store_true",
                        help="say which devices are here (and why others are not), then exit")
    parser.add_argument("--device", choices=("auto", "keyboard", "gamepad", "spacemouse"),
                        default="auto", help="auto: SpaceMouse, else gamepad, else keyboard")
    parser.add_argument("--rate", type=float, default=30.0, help="samples per second")
    parser.add_argument("--duration", type=float, default=None, help="stop after N seconds")
    parser.add_argument("--scale", type=float, default=None,
                        help="motion scale; saved in the operator's calibration")
    parser.add_argument("--calibrate", action="store_true",
                        help="measure the device's rest bias (SpaceMouse: hands off!) and save it")
    parser.add_argument("--map", action="append", default=[], metavar="CONTROL=INPUT",
                        help="gamepad: read CONTROL from INPUT (SDL form: a4, b1, h0.8, +a2, "
                             "a1~; see 'inspect'), e.g. --map right_trigger=a4; repeatable; "
                             "saved in the operator's calibration")
    parser.add_argument("-v", "--verbose", action="store_true")
    add_session_arguments(parser, "tandem-controller-bridge")
    return parser


CANDIDATES: dict[str, tuple[Callable[[], InputDevice], ...]] = {
    # spacenavd first: while it runs it has grabbed the device, and its socket is the way in.
    "spacemouse": (SpacenavdSpaceMouse, EvdevSpaceMouse),
    "gamepad": (PygameGamepad,),
    "keyboard": (KeyboardDevice,),
}


def pick_device(name: str) -> InputDevice:
    """The device named, or for ``auto`` the first that opens (SpaceMouse, gamepad, keyboard)."""
    order = list(CANDIDATES) if name == "auto" else [name]
    reasons: list[str] = []
    for kind in order:
        for make in CANDIDATES[kind]:
            device = make()
            try:
                device.open()
                return device
            except DeviceUnavailable as exc:
                reasons.append(str(exc))
    raise DeviceUnavailable("no usable device: " + "; ".join(reasons))


def configure(device: InputDevice, calibration: PoseCalibration) -> None:
    """Hand the calibration's per-device offsets to the device's mapping."""
    offsets = calibration.offsets
    if isinstance(device, SpaceMouseDevice):
        device.mapping = SpaceMouseMapping.from_offsets(offsets)
    elif isinstance(device, PygameGamepad):
        device.configure(offsets)


async def measure_spacemouse_bias(device: SpaceMouseDevice) -> list[float]:
    readings = []
    for _ in range(REST_BIAS_SAMPLES):
        readings.append(device.read_state().raw)
        await asyncio.sleep(1.0 / REST_BIAS_SAMPLES)
    return measure_rest_bias(readings)


async def calibrated(args: argparse.Namespace, device: InputDevice) -> PoseCalibration:
    """The operator's saved calibration for this device, updated by --scale / --calibrate /
    --map."""
    overrides = overrides_from_pairs(args.map)
    if overrides and not isinstance(device, PygameGamepad):
        raise CalibrationError(f"--map is for gamepads; the device is a {device.kind}")
    calibration = PoseCalibration()
    if args.operator is None:
        if args.scale is not None:
            calibration = calibration.with_changes(scale=args.scale)
        if overrides:
            calibration = calibration.with_changes(offsets=merged_offsets({}, overrides))
        return calibration
    key = DeviceKey(args.operator, device.kind, device.model)
    async with CalibrationStore(args.server, api_key=args.api_key) as store:
        saved = await store.load(key)
        changed = saved is None and (args.scale is not None or args.calibrate)
        calibration = saved or calibration
        if overrides:
            offsets = merged_offsets(calibration.offsets, overrides)
            calibration, changed = calibration.with_changes(offsets=offsets), True
        if args.scale is not None and args.scale != calibration.scale:
            calibration, changed = calibration.with_changes(scale=args.scale), True
        if args.calibrate and isinstance(device, SpaceMouseDevice):
            print("measuring the SpaceMouse rest bias: do not touch the cap...", file=sys.stderr)
            offsets = {**calibration.offsets, "bias": await measure_spacemouse_bias(device)}
            calibration, changed = calibration.with_changes(offsets=offsets), True
        if changed:
            calibration = await store.save(key, calibration)
            print(f"calibration saved for {args.operator} / {device.kind} {device.model!r}",
                  file=sys.stderr)
        elif saved is not None:
            print(f"using the saved calibration of {args.operator} / {device.kind} "
                  f"{device.model!r} (scale {saved.scale:g})", file=sys.stderr)
    return calibration


async def run(args: argparse.Namespace) -> int:
    device = pick_device(args.device)
    try:
        calibration = await calibrated(args, device)
        configure(device, calibration)
        print(f"streaming {device.kind} {device.model!r}: {device.help()}", file=sys.stderr)
        if isinstance(device, PygameGamepad) and device.layout is not None:
            print(f"gamepad layout {device.layout.name} ({device.layout.origin})",
                  file=sys.stderr)
        async with joined_session(args) as joined:
            print(f"session {joined.session_id}: {joined.client.welcome.task} on "
                  f"{joined.client.welcome.robot}", file=sys.stderr)
            stats = await run_controller_bridge(
                joined.client, device, calibration,
                BridgeOptions(rate_hz=args.rate, operator=args.operator,
                              max_duration_s=args.duration),
                status=lambda line: print(f"\r{line}", end="", file=sys.stderr, flush=True),
                clock=time.monotonic)
        print(f"\nsent {stats.samples_sent} samples and {stats.intents_sent} intents in "
              f"{stats.duration_s:.1f} s", file=sys.stderr)
    finally:
        device.close()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["inspect"]:
        return inspect_main(argv[1:])
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    if args.list_devices:
        print(report(discover()))
        return 0
    if args.rate <= 0 or (args.scale is not None and args.scale <= 0):
        parser.error("--rate and --scale must be positive")
    try:
        return asyncio.run(run(args))
    except ClientError as exc:
        print(f"\ntandem-controller-bridge: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
