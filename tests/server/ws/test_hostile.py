"""A hostile client against the real server: every fault class gets its documented answer, every
close its documented code (the transport's included), and none of it puts a traceback in the log.

The server's log is its stdout/stderr (`ServerProcess.log_path`); each test looks only at what was
written while it ran, and at the server's own lines (a session worker's lines say ``worker[``).
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import json
import os
import struct
import time
import urllib.parse

import pytest

from protocol import (
    CloseCode,
    ControllerInput,
    HandInput,
    Hello,
    Pose,
    encode,
    encode_binary,
)
from protocol.limits import MAX_CLOSE_REASON_BYTES, MAX_SEQ
from tests.server.live_server import LiveServer
from tests.server.operator_socket import OperatorSocket


def run(coroutine):
    return asyncio.run(coroutine)


class ServerLog:
    """What the server (not its workers) logs from now on."""

    def __init__(self, server: LiveServer) -> None:
        self.path = server.log_path
        self.start = self.path.stat().st_size

    def lines(self, settle_s: float = 0.3) -> list[str]:
        time.sleep(settle_s)  # stderr is line-buffered; give the last line time to land
        with open(self.path, "rb") as log:
            log.seek(self.start)
            text = log.read().decode("utf-8", "replace")
        return [line for line in text.splitlines() if line.strip() and "worker[" not in line]

    def assert_clean(self, *, allowed_warnings: int = 0) -> list[str]:
        lines = self.lines()
        text = "\n".join(lines)
        assert "Traceback" not in text and "Task exception" not in text, text
        assert not any(line.startswith("ERROR") for line in lines), text
        assert len(lines) <= allowed_warnings, text  # a client fault: one WARNING line at most
        return lines


def _bytes(reason: str) -> int:
    return len(reason.encode())


# --------------------------------------------------------------------------- close reasons


@pytest.mark.parametrize("claimed", ["é" * 64, "😀" * 64, "x" * 64, "a😀" * 32],
                         ids=["2-byte", "4-byte", "ascii", "mixed"])
def test_a_session_mismatch_closes_with_4004_whatever_the_session_id(live_server, session,
                                                                     claimed) -> None:
    log = ServerLog(live_server)

    async def scenario() -> None:
        operator = await OperatorSocket.open(live_server.ws_url, session["id"])
        await operator.send_raw(encode(Hello(v=1, seq=0, t=0.0, session_id=claimed,
                                             token=session["operator_token"])))
        code, messages = await operator.closed()
        assert code == CloseCode.SESSION_NOT_FOUND  # 1006 when the close frame was too long
        assert [m.code for m in messages] == ["session_mismatch"]
        assert claimed in messages[0].message  # the error carries it all ...
        reason = operator.ws.close_reason
        assert 0 < _bytes(reason) <= MAX_CLOSE_REASON_BYTES  # ... the close reason what fits
        assert messages[0].message.startswith(reason)  # cut on a character boundary

    run(scenario())
    log.assert_clean()


def test_an_unknown_session_with_a_long_multibyte_url_closes_with_4004(live_server) -> None:
    log = ServerLog(live_server)

    async def scenario() -> None:
        operator = await OperatorSocket.open(live_server.ws_url, urllib.parse.quote("ü" * 300))
        code, messages = await operator.closed()
        assert code == CloseCode.SESSION_NOT_FOUND
        assert messages[0].code == "session_not_found"
        assert _bytes(operator.ws.close_reason) <= MAX_CLOSE_REASON_BYTES

    run(scenario())
    log.assert_clean()


@pytest.mark.parametrize(("hello", "error"), [
    ({"v": "1"}, "invalid"), ({"v": True}, "invalid"), ({"binary": 1}, "invalid"),
    ({"seq": "0"}, "invalid"), ({"t": "0"}, "invalid"), ({"client": 7}, "invalid"),
    ({"session_id": "\\ud800"}, "malformed"),
], ids=["v-string", "v-bool", "binary-int", "seq-string", "t-string", "client-int",
        "lone-surrogate"])
def test_a_hello_of_the_wrong_types_is_refused_with_4001(live_server, session, hello, error
                                                         ) -> None:
    log = ServerLog(live_server)

    async def scenario() -> None:
        operator = await OperatorSocket.open(live_server.ws_url, session["id"])
        fields = {"type": "hello", "v": 1, "seq": 0, "t": 0.0, "session_id": session["id"],
                  "token": session["operator_token"]}
        text = json.dumps({**fields, **{k: v for k, v in hello.items() if k != "session_id"}})
        if "session_id" in hello:  # json.dumps would escape the backslash
            text = text.replace(json.dumps(session["id"]), f'"{hello["session_id"]}"')
        await operator.send_raw(text)
        code, messages = await operator.closed()
        assert code == CloseCode.AUTH_FAILED
        assert [m.code for m in messages] == [error] and messages[0].fatal
        assert _bytes(operator.ws.close_reason) <= MAX_CLOSE_REASON_BYTES

    run(scenario())
    log.assert_clean()


# --------------------------------------------------------------------------- codec faults


def _fault_frames(seq: int) -> list[tuple[str | bytes, str]]:
    """One frame per fault class of docs/protocol.md, each numbered `seq` where it has one."""
    ping = {"type": "ping", "seq": seq, "t": 1.0}
    controller = {"type": "controller", "seq": seq, "t": 1.0, "pose": {"p": [0, 0, 0]}}
    button_frame = bytearray(encode_binary(ControllerInput(seq=seq, t=0.0, pose=Pose(p=[0, 0, 0]),
                                                           buttons=["ab"])))
    button_frame[-2:] = b"\xff\xfe"  # the button's bytes: not UTF-8
    hand = HandInput(seq=seq, t=0.0, wrist=Pose(p=[0, 0, 0]), keypoints=[[0.0, 0.0, 0.0]] * 21)
    hand_frame = bytearray(encode_binary(hand))
    hand_frame[-1] = 2  # handedness: 0 or 1
    return [
        # the wrong type: never coerced
        (json.dumps({**ping, "seq": str(seq)}), "invalid"),
        (json.dumps({**ping, "t": "1"}), "invalid"),
        (json.dumps({**ping, "seq": True}), "invalid"),
        (json.dumps({**ping, "seq": float(seq)}), "invalid"),
        (json.dumps({**controller, "grip": True}), "invalid"),
        (json.dumps({"type": "device", "seq": seq, "t": 1.0, "kind": "sim", "rate_hz": "30"}),
         "invalid"),
        (json.dumps({"type": "intent", "seq": seq, "t": 1.0, "intent": 3}), "invalid"),
        (b"T\x01\x00" + json.dumps({**ping, "seq": str(seq)}).encode(), "invalid"),
        # missing, unknown, too long, out of range, not finite
        (json.dumps({"type": "ping", "seq": seq}), "invalid"),
        (json.dumps({**ping, "extra": 1}), "invalid"),
        (json.dumps({**controller, "pose": {"p": [0, 0, 0], "r": 1}}), "invalid"),
        (json.dumps({"type": "device", "seq": seq, "t": 1.0, "kind": "sim",
                     "operator": "o" * 129}), "invalid"),
        (json.dumps({**controller, "buttons": ["b"] * 33}), "invalid"),
        (json.dumps({**controller, "buttons": ["b" * 33]}), "invalid"),
        (json.dumps({**ping, "seq": MAX_SEQ + 1}), "invalid"),
        (json.dumps({**controller, "trigger": 1.5}), "invalid"),
        (json.dumps(ping).replace("1.0", "1e400"), "invalid"),
        (json.dumps(ping).replace("1.0", "NaN"), "malformed"),
        # not Unicode, truncated, trailing bytes, bad flags
        (json.dumps(ping)[:-1] + ', "x": "\\udc00"}', "malformed"),
        (b"T\x01\x00" + json.dumps(ping).encode().replace(b"ping", b"p\xffng"), "malformed"),
        (bytes(button_frame), "malformed"),
        (encode_binary(hand)[:-5], "malformed"),
        (json.dumps(ping)[:-3], "malformed"),
        (encode_binary(hand) + b"\x00", "malformed"),
        (bytes(hand_frame), "malformed"),
        # types that are not a client's, or not at all
        (json.dumps({**ping, "type": "state"}), "unknown_type"),
        (json.dumps({**ping, "type": "teleport"}), "unknown_type"),
        (json.dumps({**ping, "type": 7}), "malformed"),
    ]


def test_every_fault_class_gets_its_documented_error_and_the_socket_lives(live_server, session
                                                                          ) -> None:
    log = ServerLog(live_server)

    async def scenario() -> None:
        operator = await join_as(live_server, session)
        expected = []
        for frame, code in _fault_frames(operator.seq + 1):
            await operator.send_raw(frame)
            expected.append(code)
            await operator.ping()  # valid: resets the malformed-in-a-row count (5 on this server)
            expected.append("pong")
        replies = []
        while len(replies) < len(expected):
            message = await operator.wait_for(lambda m: m.type in ("error", "pong"))
            replies.append(message.code if message.type == "error" else "pong")
        assert replies == expected
        await operator.close()

    run(scenario())
    log.assert_clean()


def test_the_largest_seq_is_echoed_in_binary_state(live_server, session) -> None:
    """A seq the binary state cannot carry (i64) is invalid; it used to be accepted, and the state
    echoing it then killed the connection's sender."""
    log = ServerLog(live_server)

    async def scenario() -> None:
        operator = await join_as(live_server, session, binary=True)
        too_big = {"type": "controller", "seq": MAX_SEQ + 1, "t": 1.0, "pose": {"p": [0, 0, 0]}}
        await operator.send_raw(json.dumps(too_big))
        error = await operator.wait_for(lambda m: m.type == "error")
        assert error.code == "invalid" and error.ref_seq is None  # not a seq: not echoed either
        seq = await operator.controller([0.0, 0.0, 0.0])
        await operator.wait_for(lambda m: m.type == "state" and m.echo_seq == seq)
        await operator.send(ControllerInput(seq=MAX_SEQ, t=time.time(), pose=Pose(p=[0, 0, 0])))
        state = await operator.wait_for(lambda m: m.type == "state" and m.echo_seq == MAX_SEQ)
        assert state.control.source == "human"
        await operator.close()

    run(scenario())
    log.assert_clean()


async def join_as(server: LiveServer, session: dict, **kwargs) -> OperatorSocket:
    return await OperatorSocket.join(server.ws_url, session["id"], session["operator_token"],
                                     **kwargs)


# --------------------------------------------------------------------------- transport faults


class RawSocket:
    """A WebSocket client written by hand, so it can send what no library would."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader, self.writer = reader, writer

    @classmethod
    async def join(cls, server: LiveServer, session: dict) -> RawSocket:
        reader, writer = await asyncio.open_connection("127.0.0.1", server.port)
        key = base64.b64encode(os.urandom(16)).decode()
        writer.write(
            f"GET /api/v1/sessions/{session['id']}/operator HTTP/1.1\r\n"
            f"Host: 127.0.0.1:{server.port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n".encode())
        head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), 30)
        assert head.startswith(b"HTTP/1.1 101"), head
        raw = cls(reader, writer)
        await raw.send(frame(0x1, encode(Hello(v=1, seq=0, t=0.0, session_id=session["id"],
                                               token=session["operator_token"])).encode()))
        opcode, payload = await raw.read_frame()
        assert opcode == 0x1 and json.loads(payload)["type"] == "welcome"
        return raw

    async def send(self, data: bytes) -> None:
        self.writer.write(data)
        with contextlib.suppress(ConnectionError):
            await self.writer.drain()

    async def read_frame(self) -> tuple[int, bytes]:
        head = await self.reader.readexactly(2)
        length = head[1] & 0x7F
        if length == 126:
            (length,) = struct.unpack("!H", await self.reader.readexactly(2))
        elif length == 127:
            (length,) = struct.unpack("!Q", await self.reader.readexactly(8))
        return head[0] & 0x0F, await self.reader.readexactly(length)

    async def close_code(self, timeout: float = 15.0) -> int:
        """The code of the server's close frame; 1006 if the connection ends without one."""
        try:
            async with asyncio.timeout(timeout):
                while True:
                    opcode, payload = await self.read_frame()
                    if opcode == 0x8:
                        return struct.unpack("!H", payload[:2])[0] if payload else 1005
        except (asyncio.IncompleteReadError, ConnectionError):
            return CloseCode.ABNORMAL_CLOSURE
        finally:
            self.writer.close()


def frame(opcode: int, payload: bytes, *, fin: bool = True, rsv: int = 0, mask: bool = True,
          length: int | None = None) -> bytes:
    """One client frame; `length` overrides the announced payload length."""
    n = len(payload) if length is None else length
    head = bytes([(0x80 if fin else 0) | (rsv << 4) | opcode])
    bit = 0x80 if mask else 0
    if n < 126:
        head += bytes([bit | n])
    elif n < 65536:
        head += bytes([bit | 126]) + struct.pack("!H", n)
    else:
        head += bytes([bit | 127]) + struct.pack("!Q", n)
    if not mask:
        return head + payload
    key = os.urandom(4)
    return head + key + bytes(b ^ key[i % 4] for i, b in enumerate(payload))


_TRANSPORT_FAULTS = {
    "text-not-utf8": ([frame(0x1, b'{"type": "ping", "seq": 1, "t": 0, "x": "\xff"}')],
                      CloseCode.INVALID_DATA),
    "fragmented-text-not-utf8": ([frame(0x1, b'{"type": "pi', fin=False),
                                  frame(0x0, b'ng\xc3\x28"}')], CloseCode.INVALID_DATA),
    "close-reason-not-utf8": ([frame(0x8, struct.pack("!H", 1000) + b"\xff")],
                              CloseCode.INVALID_DATA),
    "unmasked": ([frame(0x1, b"{}", mask=False)], CloseCode.TRANSPORT_PROTOCOL_ERROR),
    "reserved-bits": ([frame(0x1, b"{}", rsv=0b100)], CloseCode.TRANSPORT_PROTOCOL_ERROR),
    "unknown-opcode": ([frame(0x3, b"{}")], CloseCode.TRANSPORT_PROTOCOL_ERROR),
    "orphan-continuation": ([frame(0x0, b"{}")], CloseCode.TRANSPORT_PROTOCOL_ERROR),
    "bad-close-code": ([frame(0x8, struct.pack("!H", 999))], CloseCode.TRANSPORT_PROTOCOL_ERROR),
    "close-too-short": ([frame(0x8, b"\x03")], CloseCode.TRANSPORT_PROTOCOL_ERROR),
    "ping-too-long": ([frame(0x9, b"p" * 126)], CloseCode.TRANSPORT_PROTOCOL_ERROR),
    "fragmented-ping": ([frame(0x9, b"p", fin=False)], CloseCode.TRANSPORT_PROTOCOL_ERROR),
    # Announced above the transport's cap (4 x 64 KiB): refused from the header alone.
    "above-transport-cap": ([frame(0x2, b"", length=4 * 65536 + 1)],
                            CloseCode.MESSAGE_TOO_BIG),
}


@pytest.mark.parametrize("fault", sorted(_TRANSPORT_FAULTS))
def test_transport_faults_close_with_the_documented_code_and_no_traceback(live_server, session,
                                                                          fault) -> None:
    frames, expected = _TRANSPORT_FAULTS[fault]
    log = ServerLog(live_server)

    async def scenario() -> int:
        raw = await RawSocket.join(live_server, session)
        for data in frames:
            await raw.send(data)
        return await raw.close_code()

    assert run(scenario()) == expected
    not_utf8_text = expected == CloseCode.INVALID_DATA and "text" in fault
    lines = log.assert_clean(allowed_warnings=1 if not_utf8_text else 0)
    if not_utf8_text:
        assert len(lines) == 1 and lines[0].startswith("WARNING") and "not UTF-8" in lines[0]

    async def still_serving() -> None:  # and the session takes the next operator
        operator = await join_as(live_server, session)
        await operator.ping()
        await operator.wait_for(lambda m: m.type == "pong")
        await operator.close()

    run(still_serving())
