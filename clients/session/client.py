"""`SessionClient`: one operator seat on a Tandem session, over one WebSocket (asyncio).

What it does for its caller:

- **Connect and authenticate** either natively (``Authorization: Bearer`` header) or the way a
  browser must (token inside the first ``hello``), then wait for ``welcome``.
- **Send** inputs with the sequence number and client timestamp filled in (``seq`` never goes
  backwards, not even across a resume, so the server's ordering check never trips on us).
- **Receive** in a background task: the *latest* state is kept (older ones are useless to an
  operator: latest-wins, as on the server), events are queued (they must not be lost: episode
  ends, control changes), error messages are kept for inspection.
- **Measure** round trips: protocol ping/pong, and input -> echoing state (see ``stats``).
- **Resume** after a dropped connection with the resume token from ``welcome``, within the
  server's grace period. While it reconnects, stream inputs (poses, hands) are dropped and
  counted — a stale pose is worthless after reconnecting — but intents wait for the new
  connection, because losing a "reset" or "clutch release" would surprise the operator.
- **Close** cleanly with close code 1000.

Every failure surfaces as a :class:`clients.session.errors.ClientError` subclass.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Literal, Self

from pydantic import ValidationError
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake, InvalidStatus

import protocol
from clients.session.errors import (
    AuthRejected,
    ClientProtocolError,
    ClientTimeout,
    ConnectError,
    ConnectionLost,
    InvalidInput,
)
from clients.session.inbox import Inbox
from clients.session.stats import ClientStats
from clients.session.tasks import cancel_and_wait
from clients.session.urls import operator_ws_url
from protocol import (
    ClientMessage,
    CloseCode,
    ControllerInput,
    DeviceInfo,
    ErrorMessage,
    Event,
    HandInput,
    Hello,
    Intent,
    IntentKind,
    Limits,
    Ping,
    Pose,
    Rewind,
    ServerMessage,
    State,
    Welcome,
)

log = logging.getLogger(__name__)

AuthMode = Literal["header", "hello"]
# A wire pose, or (position[3], wxyz quaternion[4]) as any iterables of numbers (numpy included).
PoseLike = Pose | tuple[Iterable[float], Iterable[float]]

# Close codes after which reconnecting cannot help: the server meant it.
TERMINAL_CLOSE_CODES: frozenset[int] = frozenset({
    CloseCode.NORMAL, CloseCode.POLICY_VIOLATION, CloseCode.MESSAGE_TOO_BIG,
    CloseCode.UNSUPPORTED_VERSION, CloseCode.AUTH_FAILED, CloseCode.AUTH_TIMEOUT,
    CloseCode.SESSION_NOT_FOUND, CloseCode.SUPERSEDED, CloseCode.SESSION_FAILED,
    CloseCode.SESSION_ENDED, CloseCode.PROTOCOL_ERROR,
})
_AUTH_CLOSE_CODES = frozenset({CloseCode.AUTH_FAILED, CloseCode.SESSION_NOT_FOUND})


@dataclass(frozen=True)
class ClientOptions:
    """How a :class:`SessionClient` talks to the server. Every limit is named here."""

    binary: bool = False
    """Send inputs in the compact binary encoding and ask for binary state."""
    auth: AuthMode = "header"
    """``header``: ``Authorization: Bearer`` on the upgrade (native); ``hello``: token in hello."""
    client_name: str = "tandem-python"
    open_timeout_s: float = 10.0
    """Upgrade plus hello -> welcome must finish within this."""
    auto_resume: bool = True
    """Reconnect with the resume token when the connection drops without a terminal close code."""
    resume_backoff_s: tuple[float, float] = (0.05, 1.0)
    """First and largest pause between reconnection attempts (doubling in between)."""
    resume_grace_s: float | None = None
    """How long to keep trying; ``None`` = the server's ``resume_grace_s`` from welcome."""
    max_pending_events: int = 1024
    """Events queue bound; past it the oldest are dropped (and counted in ``stats``)."""
    max_kept_errors: int = 256
    keepalive_interval_s: float | None = Limits.ping_interval_s
    """WebSocket-level keepalive; ``None`` disables it."""
    max_message_bytes: int = Limits.max_message_bytes


class SessionClient:
    """An operator connection to session ``session_id`` of the server at ``url``.

    ``url`` is the server's base address (``http://127.0.0.1:8000``; ws/wss/https accepted).
    Use as ``async with SessionClient(...) as client:`` or call :meth:`connect`/:meth:`close`.
    """

    def __init__(
        self,
        url: str,
        session_id: str,
        token: str,
        options: ClientOptions | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.options = options or ClientOptions()
        if self.options.auth not in ("header", "hello"):
            raise ConnectError(f"auth must be 'header' or 'hello', not {self.options.auth!r}")
        self.url = operator_ws_url(url, session_id)
        self.session_id = session_id
        self._token = token
        self._clock = clock
        self._seq = 0
        self._ws: ClientConnection | None = None
        self._reader: asyncio.Task[None] | None = None
        self._connected = asyncio.Event()
        self._closing = False
        self._lost: ConnectionLost | None = None
        self._welcome: Welcome | None = None
        self._resume_token: str | None = None
        self._device: dict[str, Any] | None = None
        self._send_lock = asyncio.Lock()
        self.stats = ClientStats.empty()
        self._inbox = Inbox(self.stats, clock, max_pending_events=self.options.max_pending_events,
                            max_kept_errors=self.options.max_kept_errors)

    # ------------------------------------------------------------------ properties

    @property
    def welcome(self) -> Welcome:
        if self._welcome is None:
            raise ConnectError("not connected yet: call connect() first")
        return self._welcome

    @property
    def state(self) -> State | None:
        """The latest state received, or ``None`` before the first one."""
        return self._inbox.state

    @property
    def connected(self) -> bool:
        return self._connected.is_set()

    @property
    def errors(self) -> list[ErrorMessage]:
        """Non-fatal error messages the server sent, oldest first (bounded)."""
        return list(self._inbox.errors)

    @property
    def closed(self) -> bool:
        """True once the client is closed by us or lost for good."""
        return self._closing or self._lost is not None

    # ------------------------------------------------------------------ lifecycle

    async def __aenter__(self) -> Self:
        await self.connect()
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        await self.close()

    async def connect(self) -> Welcome:
        """Open the WebSocket, send hello and return the server's welcome."""
        if self._ws is not None or self.closed:
            raise ConnectError("connect() may be called once per client")
        ws, welcome = await self._handshake(resume_token=None)
        self._attach(ws, welcome)
        return welcome

    async def close(self) -> None:
        """Close with code 1000 and stop the background reader. Idempotent."""
        self._closing = True
        ws, self._ws = self._ws, None
        if ws is not None:
            with contextlib.suppress(Exception):
                await ws.close(CloseCode.NORMAL, "operator done")
        reader, self._reader = self._reader, None
        try:
            if reader is not asyncio.current_task():
                await cancel_and_wait(reader)
        finally:  # closed even when the caller is cancelled while the reader stops
            self._connected.clear()
            self._inbox.close_with(ConnectionLost("client was closed"))

    async def resume(self) -> Welcome:
        """Reconnect now with the resume token (what ``auto_resume`` does by itself)."""
        if self._closing:
            raise ConnectionLost("client was closed")
        if self._resume_token is None:
            raise ConnectError("no resume token: the client never connected")
        old = self._ws
        if self._reader is not asyncio.current_task():
            # The reader may be inside a resume handshake's `wait_for`, which can swallow one
            # cancellation (see `cancel_and_wait`); a reader left running would resume beside us.
            await cancel_and_wait(self._reader)
            self._reader = None
        if old is not None:
            with contextlib.suppress(Exception):
                await old.close(CloseCode.GOING_AWAY, "resuming")
        self._lost = None
        self._connected.clear()
        ws, welcome = await self._handshake(resume_token=self._resume_token)
        self.stats.resumes += 1
        self._attach(ws, welcome)
        await self._resend_device()
        return welcome

    # ------------------------------------------------------------------ sending

    async def send_device(
        self,
        kind: str,
        *,
        frame: str = "y_up",
        handedness: str = "right",
        model: str = "",
        rate_hz: float = 30.0,
        operator: str | None = None,
    ) -> int:
        """Describe the input device. Re-sent automatically after a resume."""
        self._device = {"kind": kind, "frame": frame, "handedness": handedness, "model": model,
                        "rate_hz": rate_hz, "operator": operator}
        seq = await self._send_reliable(lambda s, t: DeviceInfo(seq=s, t=t, **self._device or {}))
        return seq

    async def send_controller(
        self,
        pose: PoseLike,
        *,
        trigger: float = 0.0,
        grip: float = 0.0,
        buttons: Sequence[str] = (),
    ) -> int | None:
        """Stream one controller sample. Returns its seq, or ``None`` if dropped while resuming."""
        wire_pose = _as_pose(pose)
        return await self._send_stream(lambda s, t: ControllerInput(
            seq=s, t=t, pose=wire_pose, trigger=trigger, grip=grip, buttons=list(buttons)))

    async def send_hand(
        self,
        wrist: PoseLike,
        keypoints: Iterable[Iterable[float]],
        *,
        confidence: float = 1.0,
        handedness: Literal["left", "right"] = "right",
        pinch: float | None = None,
    ) -> int | None:
        """Stream one hand sample (21 keypoints, wrist frame). ``None`` if dropped while
        resuming."""
        wire_pose = _as_pose(wrist)
        points = [[float(c) for c in point] for point in keypoints]
        return await self._send_stream(lambda s, t: HandInput(
            seq=s, t=t, wrist=wire_pose, keypoints=points, confidence=confidence,
            handedness=handedness, pinch=pinch))

    async def send_intent(self, intent: IntentKind | str, *, source: str = "script") -> int:
        """Send an intent; waits for a resume in progress rather than dropping it."""
        try:
            kind = IntentKind(intent)
        except ValueError:
            valid = ", ".join(k.value for k in IntentKind)
            raise InvalidInput(f"unknown intent {intent!r}; valid: {valid}") from None
        return await self._send_reliable(
            lambda s, t: Intent(seq=s, t=t, intent=kind, source=source))  # type: ignore[arg-type]

    async def rewind(self, seconds: float, *, episode: int | None = None) -> int:
        """Ask the server to rewind the episode `seconds` back (docs/protocol.md, "Rewind");
        the answer comes as events (``episode_end`` ``rewound``, then the new episode's
        ``episode_start`` with ``rewound_from``), or as a ``rewind_refused`` error naming the
        valid range. Returns the message's seq."""
        if not math.isfinite(seconds) or seconds <= 0:
            raise InvalidInput(f"rewind seconds must be a positive number, got {seconds!r}")
        return await self._send_reliable(
            lambda s, t: Rewind(seq=s, t=t, seconds=seconds, episode=episode))

    async def ping(self, timeout: float = 5.0) -> float:
        """Protocol-level round trip in seconds (also recorded in ``stats.ping_rtt``)."""
        seq: int | None = None
        try:
            async with self._send_lock:  # numbering and sending in one go (see _stamp_and_write)
                seq = self._next_seq()
                future = self._inbox.expect_pong(seq)
                await self._write(Ping(seq=seq, t=self._clock()))
            return await asyncio.wait_for(future, timeout)
        except TimeoutError:
            raise ClientTimeout(f"no pong within {timeout} s") from None
        finally:
            if seq is not None:
                self._inbox.forget_pong(seq)

    # ------------------------------------------------------------------ receiving

    async def next_state(self, timeout: float = 5.0) -> State:
        """Wait for a state newer than the latest one at the time of the call."""
        return await self._inbox.next_state(timeout)

    async def next_event(self, timeout: float | None = None) -> Event:
        """The oldest queued event, waiting up to ``timeout`` seconds (``None``: forever)."""
        return await self._inbox.next_event(timeout)

    def pop_events(self) -> list[Event]:
        """All queued events, oldest first, without waiting."""
        return self._inbox.pop_events()

    async def wait_connected(self, timeout: float | None = None) -> None:
        """Return once connected (e.g. after a resume); raise if the client is lost for good."""
        try:
            await asyncio.wait_for(self._wait_connected_or_lost(), timeout)
        except TimeoutError:
            raise ClientTimeout(f"not reconnected within {timeout} s") from None
        self._raise_if_gone()

    # ------------------------------------------------------------------ internals: handshake

    async def _handshake(self, resume_token: str | None) -> tuple[ClientConnection, Welcome]:
        headers = {}
        if self.options.auth == "header":
            headers["Authorization"] = f"Bearer {self._token}"
        try:
            ws = await connect(
                self.url,
                additional_headers=headers,
                open_timeout=self.options.open_timeout_s,
                ping_interval=self.options.keepalive_interval_s,
                # Generous: a busy server (or machine) must not look like a dead one.
                ping_timeout=None if self.options.keepalive_interval_s is None
                else 3 * self.options.keepalive_interval_s,
                max_size=self.options.max_message_bytes,
                compression=None,  # frames are small; deflate only adds latency
                proxy=None,  # an operator talks to its server directly, never via env proxies
            )
        except InvalidStatus as exc:
            status = exc.response.status_code
            if status in (401, 403, 404):
                raise AuthRejected(f"server refused the upgrade with HTTP {status}") from None
            raise ConnectError(f"server refused the upgrade with HTTP {status}") from None
        except (TimeoutError, OSError, InvalidHandshake) as exc:
            raise ConnectError(f"cannot open {self.url}: {type(exc).__name__}: {exc}") from None
        hello = Hello(
            v=protocol.PROTOCOL_VERSION,
            seq=self._next_seq(),
            t=self._clock(),
            session_id=self.session_id,
            token=self._token if self.options.auth == "hello" else None,
            resume_token=resume_token,
            client=self.options.client_name,
            binary=self.options.binary,
        )
        try:
            await ws.send(protocol.encode(hello, binary=self.options.binary))
            raw = await asyncio.wait_for(ws.recv(), self.options.open_timeout_s)
        except TimeoutError:
            await ws.close(CloseCode.NORMAL, "no welcome")
            raise ConnectError(f"no welcome within {self.options.open_timeout_s} s") from None
        except ConnectionClosed as exc:
            raise self._handshake_closed(exc) from None
        message = self._decode(raw)
        if isinstance(message, ErrorMessage):
            # The server usually follows an error with a close; read it for the code.
            code = None
            with contextlib.suppress(Exception):
                await asyncio.wait_for(ws.wait_closed(), 1.0)
                code = ws.close_code
            with contextlib.suppress(Exception):
                await ws.close()
            if code in _AUTH_CLOSE_CODES or message.code in ("auth_failed", "session_not_found"):
                raise AuthRejected(f"{message.code}: {message.message}", code)
            raise ConnectError(f"server refused hello: {message.code}: {message.message}")
        if not isinstance(message, Welcome):
            await ws.close(CloseCode.PROTOCOL_ERROR, "expected welcome")
            raise ClientProtocolError(f"expected welcome, got {type(message).__name__}")
        return ws, message

    def _handshake_closed(self, exc: ConnectionClosed) -> ConnectError:
        code = exc.rcvd.code if exc.rcvd is not None else None
        reason = exc.rcvd.reason if exc.rcvd is not None else ""
        if code in _AUTH_CLOSE_CODES:
            return AuthRejected(f"server closed the handshake: {code} {reason}".strip(), code)
        return ConnectError(f"server closed the handshake: {code} {reason}".strip())

    def _attach(self, ws: ClientConnection, welcome: Welcome) -> None:
        self._ws = ws
        self._welcome = welcome
        self._resume_token = welcome.resume_token
        self._connected.set()
        self._reader = asyncio.create_task(
            self._read_loop(ws), name=f"tandem-read-{self.session_id}"
        )

    # ------------------------------------------------------------------ internals: reading

    async def _read_loop(self, ws: ClientConnection) -> None:
        while True:
            try:
                async for raw in ws:
                    if isinstance(raw, str):
                        self.stats.text_frames += 1
                    else:
                        self.stats.binary_frames += 1
                    self._inbox.dispatch(self._decode_or_keep(raw))
                    if self._inbox.welcome is not None:
                        # A welcome mid-connection is a server bug; its token is the newest.
                        self._welcome = self._inbox.welcome
                        self._resume_token = self._welcome.resume_token
                        self._inbox.welcome = None
            except ConnectionClosed:
                pass
            if self._closing:
                return
            code = ws.close_code
            reason = ws.close_reason or ""
            self._connected.clear()
            self._inbox.fail_pongs(ConnectionLost("connection dropped before the pong", code,
                                                  reason))
            if self._inbox.fatal is not None:
                self._lose(ConnectionLost(str(self._inbox.fatal), code, reason))
                return
            if code in TERMINAL_CLOSE_CODES or not self.options.auto_resume:
                self._lose(ConnectionLost(
                    f"server closed the connection: {code} {reason}".strip(), code, reason))
                return
            replacement = await self._reconnect(code, reason)
            if replacement is None:
                return
            ws = replacement

    def _decode(self, raw: str | bytes) -> ServerMessage:
        try:
            return protocol.decode(raw, expect="server", max_bytes=self.options.max_message_bytes)
        except protocol.ProtocolError as exc:
            raise ClientProtocolError(f"unreadable server message: {exc}") from None

    def _decode_or_keep(self, raw: str | bytes) -> ServerMessage | None:
        try:
            return self._decode(raw)
        except ClientProtocolError as exc:
            # One bad frame from the server must not end the operator's session; log it.
            log.warning("%s", exc)
            return None

    # ------------------------------------------------------------------ internals: resume

    async def _reconnect(self, code: int | None, reason: str) -> ClientConnection | None:
        grace = self.options.resume_grace_s
        if grace is None:
            grace = float(self.welcome.limits.get("resume_grace_s", Limits.resume_grace_s))
        deadline = self._clock() + grace
        delay, max_delay = self.options.resume_backoff_s
        last_error: Exception | None = None
        log.info("connection dropped (%s %s); resuming for up to %.1f s", code, reason, grace)
        while not self._closing and self._clock() < deadline:
            try:
                ws, welcome = await self._handshake(resume_token=self._resume_token)
            except AuthRejected as exc:
                last_error = exc  # the token expired or the session ended: no point retrying
                break
            except (ConnectError, ClientProtocolError) as exc:
                last_error = exc
                await asyncio.sleep(min(delay, max(0.0, deadline - self._clock())))
                delay = min(max_delay, delay * 2)
                continue
            if self._closing:
                with contextlib.suppress(Exception):
                    await ws.close(CloseCode.NORMAL, "operator done")
                return None
            self.stats.resumes += 1
            self._ws, self._welcome = ws, welcome
            self._resume_token = welcome.resume_token
            self._connected.set()
            await self._resend_device()
            return ws
        self._lose(ConnectionLost(
            f"connection dropped ({code} {reason}) and could not be resumed: {last_error}",
            code, reason))
        return None

    async def _resend_device(self) -> None:
        if self._device is not None:
            device = self._device
            with contextlib.suppress(ConnectionLost):
                await self._stamp_and_write(lambda s, t: DeviceInfo(seq=s, t=t, **device))

    def _lose(self, error: ConnectionLost) -> None:
        self._lost = error
        self._connected.clear()
        self._inbox.close_with(error)

    async def _wait_connected_or_lost(self) -> None:
        while not self._connected.is_set() and not self.closed:
            # Poll the lost flag too: _lose never sets _connected.
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(self._connected.wait(), 0.05)

    def _raise_if_gone(self) -> None:
        if self._inbox.fatal is not None and not self.connected:
            raise self._inbox.fatal
        if self._lost is not None:
            raise self._lost
        if self._closing:
            raise ConnectionLost("client was closed")

    # ------------------------------------------------------------------ internals: writing

    def _next_seq(self) -> int:
        seq = self._seq
        self._seq += 1
        return seq

    def _build(self, build: Callable[[int, float], ClientMessage]) -> ClientMessage:
        seq = self._next_seq()
        try:
            return build(seq, self._clock())
        except ValidationError as exc:
            raise InvalidInput(f"cannot send: {_summarise(exc)}") from None

    async def _stamp_and_write(self, build: Callable[[int, float], ClientMessage]
                               ) -> ClientMessage:
        """Number, stamp and send one message. Under a lock: two coroutines sending at once
        (the stream and a pinger) must not put seq N+1 on the wire before seq N, which the
        server rightly rejects as out of order."""
        async with self._send_lock:
            message = self._build(build)
            await self._write(message)
            return message

    async def _write(self, message: ClientMessage) -> None:
        ws = self._ws
        if ws is None or not self._connected.is_set():
            self._raise_if_gone()
            raise ConnectionLost("not connected")
        try:
            await ws.send(protocol.encode(message, binary=self.options.binary))
        except ConnectionClosed as exc:
            raise ConnectionLost("connection dropped while sending",
                                 exc.rcvd.code if exc.rcvd else None) from None
        self.stats.sent += 1

    async def _send_stream(self, build: Callable[[int, float], ClientMessage]) -> int | None:
        self._raise_if_gone()
        if not self._connected.is_set():
            self.stats.dropped_while_disconnected += 1
            return None
        try:
            message = await self._stamp_and_write(build)
        except ConnectionLost:
            if self.closed:
                raise
            self.stats.dropped_while_disconnected += 1
            return None
        return int(message.seq)

    async def _send_reliable(self, build: Callable[[int, float], ClientMessage]) -> int:
        while True:
            await self.wait_connected()
            try:
                message = await self._stamp_and_write(build)
                return int(message.seq)
            except ConnectionLost:
                if self.closed:
                    raise
                # Dropped mid-send: the reader is resuming; send again on the new connection.
                await asyncio.sleep(0.01)


def _as_pose(pose: PoseLike) -> Pose:
    if isinstance(pose, Pose):
        return pose
    try:
        position, quaternion = pose
        return Pose(p=[float(c) for c in position], q=[float(c) for c in quaternion])
    except ValidationError as exc:
        raise InvalidInput(f"bad pose: {_summarise(exc)}") from None
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"a pose is (position[3], quaternion wxyz[4]): {exc}") from None


def _summarise(exc: ValidationError) -> str:
    return "; ".join(
        f"{'.'.join(str(p) for p in e.get('loc', ()))}: {e.get('msg', 'invalid')}"
        for e in exc.errors()[:3]
    )
