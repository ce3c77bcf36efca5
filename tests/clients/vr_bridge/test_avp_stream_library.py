"""The bridge's Vision Pro source on the real avp-stream library (runs where ``avp-stream`` is
installed, ``pip install 'tandem-vr-bridge[avp]'``; skipped elsewhere): a gRPC server speaking
avp-stream's own HandTrackingService stands in for the Tracking Streamer app on 127.0.0.1:12345,
and streams what the app streams: identity matrices until a hand is seen, the hand, then the
hand's last matrices repeated after it left the view, every 10 ms."""

from __future__ import annotations

import importlib.util
import socket
import time
from collections.abc import Iterator
from concurrent import futures

import numpy as np
import pytest

from clients.vr_bridge.avp import Z_UP_TO_Y_UP
from clients.vr_bridge.avp_source import APP_PORT, AvpStreamSource
from clients.vr_bridge.tracking import LOST_AFTER_S
from tests.clients.vr_bridge.synthetic import TrackingStreamerFeed

pytestmark = pytest.mark.skipif(importlib.util.find_spec("avp_stream") is None,
                                reason="avp-stream is not installed")
APPEARS_S, VANISHES_S = 0.5, 1.2


def _matrix(pb2, pose: np.ndarray):  # noqa: ANN001, ANN202 (generated protobuf types)
    fields = {f"m{r}{c}": float(pose[r, c]) for r in range(4) for c in range(4)}
    return pb2.Matrix4x4(**fields)


class App:
    """The Tracking Streamer app's gRPC side, as its AppModel.swift behaves."""

    def __init__(self) -> None:
        from avp_stream.grpc_msg import handtracking_pb2, handtracking_pb2_grpc

        self.pb2 = handtracking_pb2
        self.feed = TrackingStreamerFeed(time.monotonic, appears_at=APPEARS_S,
                                         vanishes_at=VANISHES_S)
        app = self

        class Servicer(handtracking_pb2_grpc.HandTrackingServiceServicer):
            def StreamHandUpdates(self, request, context):  # noqa: ANN001, ANN202, N802
                while context.is_active():
                    yield app.update()
                    time.sleep(0.01)

        self.server = __import__("grpc").server(futures.ThreadPoolExecutor(max_workers=4))
        handtracking_pb2_grpc.add_HandTrackingServiceServicer_to_server(Servicer(), self.server)
        self.server.add_insecure_port(f"127.0.0.1:{APP_PORT}")

    def update(self):  # noqa: ANN201
        latest = self.feed.latest
        message = self.pb2.HandUpdate()
        for hand, field in (("right", message.right_hand), ("left", message.left_hand)):
            # avp-stream premultiplies its YUP2ZUP onto the wrist: the app sends it without.
            wrist = np.asarray(latest[f"{hand}_wrist"])[0]
            field.wristMatrix.CopyFrom(_matrix(self.pb2, Z_UP_TO_Y_UP @ wrist))
            for joint in np.asarray(latest[f"{hand}_fingers"]):
                field.skeleton.jointMatrices.append(_matrix(self.pb2, joint))
        message.Head.CopyFrom(_matrix(self.pb2, np.eye(4)))
        return message


@pytest.fixture
def app() -> Iterator[App]:
    with socket.socket() as probe:
        if probe.connect_ex(("127.0.0.1", APP_PORT)) == 0:
            pytest.skip(f"something already listens on port {APP_PORT}")
    running = App()
    running.server.start()
    yield running
    running.server.stop(grace=None)


def test_the_real_avp_stream_through_the_bridges_source(app: App) -> None:
    source = AvpStreamSource("127.0.0.1", connect_timeout_s=10.0)
    started = time.monotonic()
    source.open()  # avp-stream's constructor returns at its first frame: identity, here
    connected = time.monotonic() - app.feed.start
    seen: list[tuple[float, float | None]] = []  # (time, confidence or None when nothing)
    streamer = source._streamer
    try:
        while time.monotonic() - app.feed.start < VANISHES_S + LOST_AFTER_S + 0.4:
            frame = source.read()
            seen.append((time.monotonic() - app.feed.start,
                         None if frame is None else frame[0].confidence))
            time.sleep(1 / 60)
    finally:
        source.close()
    assert time.monotonic() - started < 15 and connected < APPEARS_S, connected
    before = [c for t, c in seen if t < APPEARS_S - 0.05]
    tracked = [c for t, c in seen if APPEARS_S + 0.1 < t < VANISHES_S]
    lost = [c for t, c in seen if t > VANISHES_S + LOST_AFTER_S + 0.1]
    assert before and all(c is None for c in before)  # identity frames: nothing to send
    assert tracked and all(c == 1.0 for c in tracked)
    assert lost and all(c == 0.0 for c in lost)
    # close() ran the streamer's cleanup(), which takes it off avp-stream's list of streamers.
    from avp_stream import streamer as avp_streamer

    assert streamer is not None and streamer not in avp_streamer._active_streamers
