"""Connecting to a headset that is not there, misnamed, or whose avp-stream is broken: each fails
within the connect timeout with a message that says what to check."""

from __future__ import annotations

import importlib.util
import sys
import threading
import time
from pathlib import Path

import pytest

from clients.vr_bridge.avp_source import (
    AvpStreamSource,
    check_reachable,
    connect_streamer,
    import_streamer,
    resolve_ipv4,
)
from clients.vr_bridge.cli import main
from clients.vr_bridge.errors import HandSourceUnavailable
from tests.clients.conftest import free_port
from tests.clients.vr_bridge.synthetic import TrackingStreamerFeed

AVP_INSTALLED = importlib.util.find_spec("avp_stream") is not None


def test_host_names_resolve_and_bad_names_or_room_codes_say_what_to_give() -> None:
    assert resolve_ipv4("10.0.0.7", 1.0) == "10.0.0.7"
    assert resolve_ipv4("localhost", 5.0) == "127.0.0.1"
    with pytest.raises(HandSourceUnavailable, match="cannot resolve 'no-such-headset.invalid'"
                       ".*IP address the Tracking Streamer app shows"):
        resolve_ipv4("no-such-headset.invalid", 5.0)
    with pytest.raises(HandSourceUnavailable, match="room code.*not supported"):
        resolve_ipv4("ABC-1234", 5.0)


def test_a_closed_port_is_refused_at_once_with_what_to_check() -> None:
    port = free_port()  # nothing listens there
    started = time.monotonic()
    with pytest.raises(HandSourceUnavailable) as caught:
        check_reachable("127.0.0.1", 2.0, port=port, address="avp.local")
    assert time.monotonic() - started < 1.0
    message = str(caught.value)
    assert f"127.0.0.1:{port}" in message and "refused" in message.lower()
    assert "Tracking Streamer app" in message and "Start" in message and "avp.local" in message


def test_an_unroutable_address_fails_within_the_timeout() -> None:
    started = time.monotonic()
    with pytest.raises(HandSourceUnavailable, match="192.0.2.1.*Tracking Streamer"):
        check_reachable("192.0.2.1", 0.5)  # TEST-NET-1: never answers
    assert time.monotonic() - started < 1.5


def test_a_streamer_that_never_delivers_a_frame_times_out() -> None:
    # avp-stream 2.51's constructor returns only once a first frame arrived (it loops on
    # ``while self.latest is None``): with the app open but not streaming it never returns.
    never = threading.Event()

    def constructor() -> TrackingStreamerFeed:
        never.wait()
        return TrackingStreamerFeed(time.monotonic)

    started = time.monotonic()
    with pytest.raises(HandSourceUnavailable, match="no hand-tracking data from avp.local "
                       "within 0.3 s: is the Tracking Streamer app open"):
        connect_streamer(constructor, 0.3, "avp.local")
    assert time.monotonic() - started < 1.0


def test_a_connected_streamer_is_returned_and_cleaned_up_on_close() -> None:
    class Streamer(TrackingStreamerFeed):
        cleaned = 0

        def cleanup(self) -> None:  # avp-stream's VisionProStreamer.cleanup
            self.cleaned += 1

    streamer = connect_streamer(lambda: Streamer(time.monotonic), 1.0, "avp.local")
    source = AvpStreamSource("avp.local")
    source.attach(streamer)
    deadline = time.monotonic() + 1.0
    while source.read() is None:  # the hand counts as tracked once its pose changed
        assert time.monotonic() < deadline
        time.sleep(0.005)
    source.close()
    source.close()  # idempotent
    assert isinstance(streamer, Streamer) and streamer.cleaned == 1


def test_a_missing_dependency_of_avp_stream_is_named(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    if AVP_INSTALLED or importlib.util.find_spec("aiortc") is not None:
        pytest.skip("needs avp-stream and aiortc absent, to stand in an avp_stream without aiortc")
    # avp_stream/streamer.py 2.51 imports aiortc at module level: a package that does the same
    # fails the way an install without aiortc does.
    package = tmp_path / "avp_stream"
    package.mkdir()
    (package / "__init__.py").write_text("from aiortc import VideoStreamTrack\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "avp_stream", raising=False)
    with pytest.raises(HandSourceUnavailable, match="dependency module 'aiortc' is missing"):
        import_streamer()


def test_the_cli_fails_within_its_connect_timeout(capsys: pytest.CaptureFixture[str]) -> None:
    started = time.monotonic()
    code = main(["avp", "--ip", "192.0.2.1", "--connect-timeout", "1",
                 "--server", "http://127.0.0.1:9"])
    assert code == 1 and time.monotonic() - started < 3.0
    err = capsys.readouterr().err
    if AVP_INSTALLED:
        assert "192.0.2.1" in err and "Tracking Streamer app" in err
    else:
        assert "avp-stream is not installed" in err

