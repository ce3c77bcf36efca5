"""`AvpStreamSource`: a Vision Pro running the Tracking Streamer app, read latest-wins through
avp-stream's ``VisionProStreamer`` (frames converted by `clients.vr_bridge.avp`, judged tracked or
not by `clients.vr_bridge.tracking`).

Connecting (`open`) fails within ``connect_timeout_s`` (default `CONNECT_TIMEOUT_S`) with a
`HandSourceUnavailable` that says what to check, where avp-stream 2.51 itself would wait forever:
its constructor loops until a first frame arrives, and it takes anything that is not a dotted
IPv4 address for a cross-network room code, which never fills ``.latest``. So the bridge

1. imports avp-stream (a missing dependency is named: cv2, aiortc, av, grpc...);
2. resolves a host name (``avp.local``) to an IPv4 address itself, and refuses a room code;
3. checks that the app's gRPC port (`APP_PORT`) accepts a TCP connection;
4. runs the blocking constructor on a daemon thread and waits for it only until the deadline.

`close` calls the streamer's ``cleanup()``. A constructor abandoned at the deadline never
returned its streamer, so there is nothing to clean up: avp-stream's own exit hook does it.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import ipaddress
import re
import socket
import threading
import time
from collections.abc import Callable
from typing import Any, Protocol

from clients.vr_bridge.avp import avp_hand
from clients.vr_bridge.errors import HandSourceUnavailable
from clients.vr_bridge.hand_sample import Handedness, HandSample
from clients.vr_bridge.tracking import LOST_AFTER_S, HandTracking

CONNECT_TIMEOUT_S = 10.0
APP_PORT = 12345
"""The Tracking Streamer app's gRPC port (avp-stream connects to ``<ip>:12345``)."""
ROOM_CODE = re.compile(r"[A-Za-z]{3}-\d{4}")
"""avp-stream's cross-network room codes look like ``ABC-1234``."""
AVP_INSTALL = "pip install 'tandem-vr-bridge[avp]'"
CHECKS = ("is the Tracking Streamer app open on the headset with Start pressed; is {address} "
          "the address the app shows; are both machines on the same network, with TCP port "
          f"{APP_PORT} not blocked by a firewall?")


class Streamer(Protocol):
    """What the bridge uses of avp-stream's ``VisionProStreamer``."""

    @property
    def latest(self) -> Any:
        """The latest frame (a dict), or None before the first."""


def resolve_ipv4(address: str, timeout_s: float) -> str:
    """`address` as a dotted IPv4 address: itself, or a host name resolved within `timeout_s`."""
    try:
        return str(ipaddress.IPv4Address(address))
    except ValueError:
        pass
    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
        # getaddrinfo has no timeout of its own (an mDNS name can take seconds to fail).
        future = pool.submit(socket.getaddrinfo, address, APP_PORT, socket.AF_INET,
                             socket.SOCK_STREAM)
        try:
            infos = future.result(timeout=timeout_s)
        except concurrent.futures.TimeoutError:
            raise HandSourceUnavailable(
                f"could not resolve {address!r} within {timeout_s:g} s: give the IP address the "
                "Tracking Streamer app shows instead") from None
        except (socket.gaierror, UnicodeError) as exc:
            if ROOM_CODE.fullmatch(address):
                raise HandSourceUnavailable(
                    f"{address!r} looks like an avp-stream room code: cross-network mode is not "
                    "supported by the bridge; give the IP address the Tracking Streamer app "
                    "shows (same network)") from None
            raise HandSourceUnavailable(
                f"cannot resolve {address!r} ({exc}): check the name, or give the IP address "
                "the Tracking Streamer app shows") from None
    return str(infos[0][4][0])


def check_reachable(ip: str, timeout_s: float, *, port: int = APP_PORT,
                    address: str | None = None) -> None:
    """A TCP connection to the app's port, or a `HandSourceUnavailable` saying what to check."""
    try:
        with socket.create_connection((ip, port), timeout=timeout_s):
            return
    except TimeoutError:
        why = f"no answer within {timeout_s:g} s"
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
    raise HandSourceUnavailable(f"cannot reach the Vision Pro at {ip}:{port} ({why}): "
                                + CHECKS.format(address=address or ip))


def import_streamer() -> Callable[..., Streamer]:
    """avp-stream's ``VisionProStreamer``; an import failure names the missing module."""
    try:
        from avp_stream import VisionProStreamer
    except ModuleNotFoundError as exc:
        missing = (exc.name or "").split(".")[0]
        if missing in ("", "avp_stream"):
            raise HandSourceUnavailable(f"avp-stream is not installed ({AVP_INSTALL})") from None
        raise HandSourceUnavailable(
            f"avp-stream is installed but cannot be imported: its dependency module {missing!r} "
            f"is missing ({exc}); reinstall with {AVP_INSTALL}") from None
    except ImportError as exc:  # a compiled dependency that is present but cannot load
        raise HandSourceUnavailable(f"avp-stream cannot be imported: {exc}") from None
    return VisionProStreamer  # type: ignore[no-any-return]


def connect_streamer(factory: Callable[[], Streamer], timeout_s: float, address: str
                     ) -> Streamer:
    """Run `factory` (which blocks until the first frame, or forever) on a daemon thread and
    return its streamer once it has a frame, or raise after `timeout_s`."""
    done = threading.Event()
    result: dict[str, Any] = {}

    def build() -> None:
        try:
            result["streamer"] = factory()
        except Exception as exc:  # noqa: BLE001 (reported to the caller below)
            result["error"] = exc
        finally:
            done.set()

    deadline = time.monotonic() + timeout_s
    threading.Thread(target=build, name="avp-connect", daemon=True).start()
    done.wait(timeout_s)
    if "error" in result:
        error = result["error"]
        raise HandSourceUnavailable(f"avp-stream failed to connect to {address}: "
                                    f"{type(error).__name__}: {error}") from None
    streamer = result.get("streamer")
    while streamer is not None and streamer.latest is None and time.monotonic() < deadline:
        time.sleep(0.02)
    if streamer is None or streamer.latest is None:
        raise HandSourceUnavailable(
            f"no hand-tracking data from {address} within {timeout_s:g} s: "
            + CHECKS.format(address=address))
    return streamer


class AvpStreamSource:
    """Latest-wins reader of a Vision Pro running the Tracking Streamer app."""

    model = "apple-vision-pro"

    def __init__(self, address: str, handedness: Handedness = "right", *,
                 connect_timeout_s: float = CONNECT_TIMEOUT_S,
                 lost_after_s: float = LOST_AFTER_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if connect_timeout_s <= 0:
            raise ValueError(f"connect_timeout_s must be > 0, got {connect_timeout_s}")
        self.address = address
        self.handedness = handedness
        self.connect_timeout_s = connect_timeout_s
        self._tracking = HandTracking(lost_after_s=lost_after_s, clock=clock)
        self._streamer: Streamer | None = None
        self._last_tracked: HandSample | None = None

    @property
    def other_hand(self) -> Handedness:
        return "left" if self.handedness == "right" else "right"

    def open(self) -> None:
        """Connect, or raise `HandSourceUnavailable` within ``connect_timeout_s``."""
        deadline = time.monotonic() + self.connect_timeout_s

        def left() -> float:
            return max(0.05, deadline - time.monotonic())

        streamer_class = import_streamer()
        ip = resolve_ipv4(self.address, left())
        check_reachable(ip, left(), address=self.address)
        self.attach(connect_streamer(lambda: streamer_class(ip=ip, record=False), left(),
                                     self.address))

    def attach(self, streamer: Streamer) -> None:
        """Read from an already connected streamer (anything with avp-stream's ``latest``)."""
        self._streamer = streamer

    def read(self) -> tuple[HandSample, float | None] | None:
        """(the driving hand, the other hand's pinch distance or None when that hand is not
        tracked), or None while the driving hand has never been tracked. A driving hand that
        is no longer tracked comes back where it was last seen with confidence 0 and no
        pinch: the server holds (``failure:tracking_lost``) and nothing closes the hand."""
        latest = None if self._streamer is None else self._streamer.latest
        if latest is None:
            return None
        states = self._tracking.update(latest)
        other = latest.get(f"{self.other_hand}_pinch_distance")
        other_pinch = None if states[self.other_hand] != "tracked" or other is None \
            else float(other)
        if states[self.handedness] == "tracked":
            self._last_tracked = avp_hand(latest, self.handedness)
            return self._last_tracked, other_pinch
        if self._last_tracked is None:
            return None
        return dataclasses.replace(self._last_tracked, confidence=0.0, pinch=None), other_pinch

    def close(self) -> None:
        streamer, self._streamer = self._streamer, None
        cleanup = getattr(streamer, "cleanup", None)
        if callable(cleanup):
            cleanup()
