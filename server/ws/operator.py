"""``/api/v1/sessions/{id}/operator``: the operator WebSocket.

Before the handshake, a browser's ``Origin`` must be the server's own or one of
``TANDEM_ALLOWED_ORIGINS`` (`server.auth.origin`; no Origin at all is a native client and may):
otherwise the WebSocket handshake is refused with HTTP 403.

Handshake: the first message must be ``hello`` (within ``hello_timeout_s``). Credentials: the
session's operator token in ``hello.token`` (browsers cannot set headers on a WebSocket) or in an
``Authorization: Bearer`` header (native clients), or a valid ``resume_token``. ``hello`` always
carries the protocol version. The answer is ``welcome`` or an ``error`` plus a close code from
`protocol.CloseCode`.

After the handshake every frame passes, in this order: the size limit (error + close
MESSAGE_TOO_BIG), the rate limit (dropped; a ``rate_limited`` error at most once a second; close
POLICY_VIOLATION after ``rate_violations_before_close`` seconds of continuous violation, see
`server.ws.ratelimit`), decoding (strict types, `protocol.codec`; an error; close PROTOCOL_ERROR
after too many in a row), the per-connection ``seq`` order (stale or repeated seq ->
``out_of_order`` error, not applied). Nothing a client sends raises out of this handler: the
receive loop only ever ends because the client left or we closed it. Nor does any of it log a
traceback: a client's fault is at most one WARNING line (`server.ws.transport_log` does the same
for what the transport logs).
"""

from __future__ import annotations

import asyncio
import json
import logging
import time

from fastapi import APIRouter, WebSocket

from protocol import (
    PROTOCOL_VERSION,
    SUPPORTED_VERSIONS,
    ClientMessage,
    CloseCode,
    ControllerInput,
    DeviceInfo,
    EventKind,
    HandInput,
    Hello,
    Intent,
    Limits,
    Ping,
    Pong,
    ProtocolError,
    Rewind,
    Welcome,
    decode,
)
from protocol.limits import MAX_SEQ
from server.api.deps import ManagerDep, SettingsDep
from server.auth.origin import origin_allowed
from server.cluster.forwarding import elsewhere
from server.sessions.manager import SessionManager
from server.sessions.session import LiveSession
from server.worker.alignment import alignment_message
from server.ws.connection import OperatorConnection
from server.ws.ratelimit import RateGuard, RateVerdict
from server.ws.transport_log import install_client_fault_filter

log = logging.getLogger(__name__)
router = APIRouter()
install_client_fault_filter()  # with this router, i.e. when the app is built

FRAMES: dict[str, str] = {
    "base": "robot base frame (URDF root link): +x forward, +y left, +z up, metres; every pose "
            "in state (ee_pose, objects) is in it",
    "tracking": "the operator device's tracking frame, as announced by device.frame: y_up = "
                "OpenXR/WebXR (+y up, -z forward), z_up = robotics (+z up, +x forward)",
    "wrist": "hand keypoints: metres in the frame of the wrist pose sent beside them",
    "alignment": "delta_base = scale * R @ delta_tracking while the clutch is engaged; rotations "
                 "are applied in the base frame about the end effector",
}


def bearer_token(header: str | None) -> tuple[str | None, bool]:
    """(token, well_formed) from an Authorization header; no header is well formed."""
    if header is None:
        return None, True
    scheme, _, token = header.strip().partition(" ")
    if scheme.lower() != "bearer" or not token.strip():
        return None, False
    return token.strip(), True


def _peek_seq(data: str | bytes) -> int | None:
    """The ``seq`` of an invalid JSON message when it can be read, for ``error.ref_seq``."""
    if not isinstance(data, str):
        return None
    try:
        value = json.loads(data)
    except (ValueError, RecursionError):
        return None
    seq = value.get("seq") if isinstance(value, dict) else None
    return seq if type(seq) is int and 0 <= seq <= MAX_SEQ else None


def _limits_dict(limits: Limits) -> dict[str, float]:
    return {name: float(value) for name, value in vars(limits).items()}


class OperatorEndpoint:
    def __init__(self, websocket: WebSocket, session_id: str, manager: SessionManager,
                 limits: Limits) -> None:
        self.websocket = websocket
        self.session_id = session_id
        self.manager = manager
        self.limits = limits
        self.conn = OperatorConnection(websocket)
        self.session: LiveSession | None = None

    async def run(self) -> None:
        await self.websocket.accept()
        self.conn.start()
        try:
            session = await self._handshake()
            if session is not None:
                self.session = session
                await self._serve(session)
        finally:
            if self.session is not None and self.session.seat.detach(self.conn):
                self.session.operator_disconnected(self.conn.id)
            self.conn.close(CloseCode.NORMAL)
            await self.conn.wait_closed(2.0)

    def _reject(self, close_code: int, error_code: str, message: str,
                ref_seq: int | None = None) -> None:
        self.conn.error(error_code, message, ref_seq=ref_seq, fatal=True)
        self.conn.close(close_code, message)

    async def _receive(self) -> str | bytes | None:
        message = await self.websocket.receive()
        if message["type"] == "websocket.disconnect":
            return None
        text = message.get("text")
        return text if text is not None else message.get("bytes")

    # ------------------------------------------------------------------ handshake

    async def _handshake(self) -> LiveSession | None:
        header_token, header_ok = bearer_token(self.websocket.headers.get("authorization"))
        if not header_ok:
            self._reject(CloseCode.AUTH_FAILED, "auth_failed",
                         "the Authorization header must be 'Bearer <token>'")
            return None
        session = self.manager.find(self.session_id)
        if session is None or not session.live:
            state = "has ended" if session is not None else "does not exist"
            message = f"session {self.session_id} {state}"
            if session is None:  # another server's, perhaps (servers sharing a database)
                app_state = self.websocket.app.state
                redirect = await asyncio.to_thread(
                    elsewhere, getattr(app_state, "database", None),
                    getattr(app_state, "server_id", None), self.session_id)
                message = redirect or message
            self._reject(CloseCode.SESSION_NOT_FOUND, "session_not_found", message)
            return None
        try:
            data = await asyncio.wait_for(self._receive(), self.limits.hello_timeout_s)
        except TimeoutError:
            self._reject(CloseCode.AUTH_TIMEOUT, "auth_timeout",
                         f"no hello within {self.limits.hello_timeout_s:g} s")
            return None
        if data is None:
            return None
        try:
            hello = decode(data, expect="client", max_bytes=self.limits.max_message_bytes)
        except ProtocolError as exc:
            code = (CloseCode.MESSAGE_TOO_BIG if exc.code == "too_large"
                    else CloseCode.AUTH_FAILED)
            self._reject(code, exc.code, f"expected hello: {exc}", _peek_seq(data))
            return None
        if not isinstance(hello, Hello):
            self._reject(CloseCode.AUTH_FAILED, "expected_hello",
                         f"the first message must be hello, not {hello.type}", hello.seq)
            return None
        return self._admit(session, hello, header_token)

    def _admit(self, session: LiveSession, hello: Hello, header_token: str | None
               ) -> LiveSession | None:
        if hello.session_id != self.session_id:
            self._reject(CloseCode.SESSION_NOT_FOUND, "session_mismatch",
                         f"hello names session {hello.session_id!r}, the URL "
                         f"{self.session_id!r}", hello.seq)
            return None
        if header_token is not None and hello.token is not None and hello.token != header_token:
            self._reject(CloseCode.AUTH_FAILED, "auth_failed",
                         "hello.token and the Authorization header disagree", hello.seq)
            return None
        token = hello.token if hello.token is not None else header_token
        if not (session.token_valid(token) or session.seat.resume_token_valid(hello.resume_token)):
            self._reject(CloseCode.AUTH_FAILED, "auth_failed",
                         "missing or wrong operator token (or an expired resume token)", hello.seq)
            return None
        if hello.v not in SUPPORTED_VERSIONS:
            supported = ", ".join(str(v) for v in sorted(SUPPORTED_VERSIONS))
            self._reject(CloseCode.UNSUPPORTED_VERSION, "unsupported_version",
                         f"protocol version {hello.v} is not supported; supported: {supported}",
                         hello.seq)
            return None
        if not session.live:
            self._reject(CloseCode.SESSION_NOT_FOUND, "session_not_found",
                         f"session {self.session_id} has ended", hello.seq)
            return None
        self.conn.binary = hello.binary
        grant = session.seat.attach(self.conn, hello.resume_token)
        current = session.current_episode
        self.conn.send(Welcome(
            v=PROTOCOL_VERSION, seq=0, t=0.0, session_id=session.id,
            resume_token=grant.resume_token, resumed=grant.resumed, task=session.task,
            robot=session.robot, mode=session.mode, control_hz=session.control_hz,
            state_hz=session.control_hz, joint_names=session.joint_names, frames=FRAMES,
            limits=_limits_dict(self.limits), alignment=alignment_message("y_up"),
            episode=current.index if current is not None else None,
        ))
        session.operator_connected(self.conn.id, grant.resumed)
        self._last_seq = hello.seq
        log.info("session %s: operator connection %d (client %r, resumed=%s)", session.id,
                 self.conn.id, hello.client, grant.resumed)
        return session

    # ------------------------------------------------------------------ message loop

    async def _serve(self, session: LiveSession) -> None:
        limits = self.limits
        guard = RateGuard(limits.max_messages_per_s, limits.burst,
                          limits.rate_violations_before_close)
        malformed = 0
        while True:
            data = await self._receive()
            received_at = time.monotonic()
            if data is None or self.conn.is_closing:
                return
            size = len(data.encode()) if isinstance(data, str) else len(data)
            if size > limits.max_message_bytes:
                self._reject(CloseCode.MESSAGE_TOO_BIG, "too_large",
                             f"message of {size} bytes exceeds the "
                             f"{limits.max_message_bytes}-byte limit")
                return
            verdict = guard.check()
            if verdict is RateVerdict.DROP:
                continue
            if verdict is RateVerdict.DROP_AND_WARN:
                self.conn.error("rate_limited", f"over {limits.max_messages_per_s:g} messages/s "
                                f"(burst {limits.burst}); excess messages are dropped")
                continue
            if verdict is RateVerdict.CLOSE:
                self._reject(CloseCode.POLICY_VIOLATION, "rate_limited",
                             f"over {limits.max_messages_per_s:g} messages/s for "
                             f"{guard.violation_s:.1f} s")
                return
            try:
                message = decode(data, expect="client", max_bytes=limits.max_message_bytes)
            except ProtocolError as exc:
                malformed += 1
                if malformed >= limits.malformed_before_close:
                    self._reject(CloseCode.PROTOCOL_ERROR, exc.code,
                                 f"{malformed} invalid messages in a row; last: {exc}")
                    return
                self.conn.error(exc.code, str(exc), ref_seq=_peek_seq(data))
                continue
            malformed = 0
            if message.seq <= self._last_seq:
                self.conn.error("out_of_order", f"seq {message.seq} is not after "
                                f"{self._last_seq}; message ignored", ref_seq=message.seq)
                continue
            self._last_seq = message.seq
            self._dispatch(session, message, received_at)

    def _dispatch(self, session: LiveSession, message: ClientMessage, received_at: float) -> None:
        if isinstance(message, (ControllerInput, HandInput)):
            session.forward_sample(message, received_at)
        elif isinstance(message, (Intent, Rewind)):  # in order, each once; a refused rewind
            session.forward_intent(message, received_at)  # is answered rewind_refused
        elif isinstance(message, Ping):
            self.conn.send(Pong(seq=0, t=0.0, echo_seq=message.seq, echo_t=message.t))
        elif isinstance(message, DeviceInfo):
            session.forward_device(message, self.conn.id)
            self.conn.event(EventKind.DEVICE, data={
                "kind": message.kind, "frame": message.frame,
                "alignment": alignment_message(message.frame).model_dump()})
        elif isinstance(message, Hello):
            self.conn.error("out_of_order", "hello was already received on this connection",
                            ref_seq=message.seq)


@router.websocket("/sessions/{session_id}/operator")
async def operator_socket(websocket: WebSocket, session_id: str, manager: ManagerDep,
                          settings: SettingsDep) -> None:
    origin = websocket.headers.get("origin")
    if not origin_allowed(origin, websocket.headers.get("host"), settings.allowed_origins):
        # Before accept: the handshake is answered 403 and no session is looked up.
        log.warning("operator socket of session %s refused: Origin %r is not allowed "
                    "(TANDEM_ALLOWED_ORIGINS)", session_id, origin)
        await websocket.close(code=CloseCode.POLICY_VIOLATION)
        return
    await OperatorEndpoint(websocket, session_id, manager, settings.protocol_limits).run()
