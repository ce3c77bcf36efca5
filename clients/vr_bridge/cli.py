"""``tandem-vr-bridge``: Apple Vision Pro hand tracking, or a recorded file, to a Tandem session.

    tandem-vr-bridge avp --ip 192.168.1.20 --operator alice [--record hands.jsonl]
    tandem-vr-bridge avp --ip avp.local --connect-timeout 5 --operator alice
    tandem-vr-bridge avp --ip 192.168.1.20 --operator alice --calibrate-forward
    tandem-vr-bridge replay hands.jsonl --session ID --token T [--speed 1] [--loops 1]

Exit status: 0 after a normal stop; 1 on a connection, device or file error; 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import sys
import time
from collections.abc import Sequence

from clients.controller_bridge.calibration import (
    CalibrationStore,
    DeviceKey,
    PoseCalibration,
    forward_alignment,
)
from clients.controller_bridge.joining import add_session_arguments, joined_session
from clients.session.errors import ClientError
from clients.vr_bridge.avp_source import CONNECT_TIMEOUT_S, AvpStreamSource
from clients.vr_bridge.recording import RecordingHeader, RecordingWriter, read_recording
from clients.vr_bridge.replay import ReplayOptions, replay
from clients.vr_bridge.runtime import stream_hands
from clients.vr_bridge.sender import MessageSender

FORWARD_STROKE_S = 3.0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tandem-vr-bridge",
                                     description="Stream tracked hands to a Tandem session.")
    sub = parser.add_subparsers(dest="source", required=True)
    avp = sub.add_parser("avp", help="Apple Vision Pro via avp-stream (Tracking Streamer app)")
    avp.add_argument("--ip", "--address", dest="ip", required=True,
                     help="the Vision Pro's IP address (as the Tracking Streamer app shows it) "
                          "or host name (avp.local)")
    avp.add_argument("--connect-timeout", type=float, default=CONNECT_TIMEOUT_S,
                     help="give up connecting after this many seconds (default "
                          f"{CONNECT_TIMEOUT_S:g}), saying what to check")
    avp.add_argument("--hand", choices=("right", "left"), default="right",
                     help="the driving hand; the other hand's pinch is the clutch")
    avp.add_argument("--rate", type=float, default=60.0, help="samples per second at most")
    avp.add_argument("--duration", type=float, default=None)
    avp.add_argument("--record", default=None, help="also write what is sent to this file")
    avp.add_argument("--calibrate-forward", action="store_true",
                     help=f"first move the driving hand ~20 cm towards the robot within "
                          f"{FORWARD_STROKE_S:g} s: re-aims 'forward', saved per operator")
    avp.add_argument("--scale", type=float, default=None, help="motion scale (saved)")
    add_session_arguments(avp, "tandem-vr-bridge")
    rep = sub.add_parser("replay", help="replay a recording at its original timing")
    rep.add_argument("file", help="a tandem-hand-recording JSONL file")
    rep.add_argument("--speed", type=float, default=1.0)
    rep.add_argument("--loops", type=int, default=1)
    add_session_arguments(rep, "tandem-vr-bridge")
    parser.add_argument("-v", "--verbose", action="store_true")
    return parser


async def _forward_stroke(source: AvpStreamSource) -> PoseCalibration:
    print(f"move your {source.handedness} hand towards the robot now "
          f"({FORWARD_STROKE_S:g} s)...", file=sys.stderr)
    first = source.read()
    await asyncio.sleep(FORWARD_STROKE_S)
    last = source.read()
    if first is None or last is None or min(first[0].confidence, last[0].confidence) == 0.0:
        raise ClientError(f"the {source.handedness} hand was not tracked during the forward "
                          "stroke; keep it in view and try again")
    rotation = forward_alignment(first[0].wrist_position, last[0].wrist_position, "y_up")
    return PoseCalibration(rotation=rotation)


async def run_avp(args: argparse.Namespace) -> int:
    source = AvpStreamSource(args.ip, args.hand, connect_timeout_s=args.connect_timeout)
    try:
        # avp-stream connects with blocking calls: keep them off the event loop.
        await asyncio.to_thread(source.open)
        return await _stream_avp(args, source)
    finally:
        source.close()


async def _stream_avp(args: argparse.Namespace, source: AvpStreamSource) -> int:
    calibration = PoseCalibration()
    key = DeviceKey(args.operator, "vr_hand", source.model) if args.operator else None
    async with CalibrationStore(args.server, api_key=args.api_key) as store:
        saved = await store.load(key) if key else None
        calibration = saved or calibration
        changed = False
        if args.calibrate_forward:
            aimed = await _forward_stroke(source)
            calibration, changed = calibration.with_changes(rotation=aimed.rotation), True
        if args.scale is not None:
            calibration, changed = calibration.with_changes(scale=args.scale), True
        if changed and key:
            calibration = await store.save(key, calibration)
            print(f"calibration saved for {args.operator}", file=sys.stderr)
    recorder = None
    if args.record:
        recorder = RecordingWriter(args.record, RecordingHeader(
            device={"kind": "vr_hand", "model": source.model, "handedness": args.hand,
                    "rate_hz": args.rate}, source="avp"))
    try:
        async with joined_session(args) as joined:
            await joined.client.send_device("vr_hand", frame="y_up", handedness=args.hand,
                                            model=source.model, rate_hz=args.rate,
                                            operator=args.operator)
            stats = await stream_hands(source, MessageSender(joined.client, recorder),
                                       rate_hz=args.rate, calibration=calibration,
                                       max_duration_s=args.duration,
                                       should_stop=lambda: joined.client.closed)
        print(f"sent {stats.sent} hand samples, {stats.intents} clutch intents in "
              f"{stats.duration_s:.1f} s", file=sys.stderr)
    finally:
        if recorder is not None:
            recorder.close()
    return 0


async def run_replay(args: argparse.Namespace) -> int:
    recording = read_recording(args.file)
    device = recording.header.device
    async with joined_session(args) as joined:
        await joined.client.send_device(
            "replay", frame=recording.header.frame,
            handedness=device.get("handedness", "right"),
            model=f"replay:{device.get('model', recording.header.source)}"[:128],
            rate_hz=float(device.get("rate_hz", 60.0)), operator=args.operator)
        stats = await replay(recording, MessageSender(joined.client),
                             ReplayOptions(speed=args.speed, loops=args.loops),
                             clock=time.monotonic, should_stop=lambda: joined.client.closed)
    print(f"replayed {stats.sent} messages ({stats.dropped} dropped, {stats.late} late, worst "
          f"{stats.max_lateness_s * 1000:.0f} ms) in {stats.duration_s:.1f} s", file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    if args.source == "replay" and (args.speed <= 0 or args.loops < 1):
        parser.error("--speed must be > 0 and --loops >= 1")
    if args.source == "avp" and args.connect_timeout <= 0:
        parser.error("--connect-timeout must be > 0")
    try:
        return asyncio.run(run_avp(args) if args.source == "avp" else run_replay(args))
    except ClientError as exc:
        print(f"tandem-vr-bridge: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
