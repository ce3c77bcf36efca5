"""Every limit of the protocol, named, defaulted and documented in one place.

`Limits` holds the limits a server may configure (announced in ``welcome.limits``); the constants
below are fixed by the protocol version (field sizes and ranges the message models and the binary
layout enforce). ``docs/protocol.md`` ("Limits") lists both.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

MAX_SEQ: int = 2**63 - 1
"""Largest ``seq`` (and ``echo_seq``/``ref_seq``): the binary layouts carry it as a signed 64-bit
integer (``state.echo_seq``), so a larger one could not be echoed back."""

MAX_BINARY_STRING_BYTES: int = 255
"""A string in the binary layouts is ``u8 length + UTF-8``; the encoder refuses a longer one."""

MAX_BUTTON_NAME_CHARS: int = 32
"""``controller.buttons`` entries: at most 32 characters (<= 128 bytes of UTF-8, so every valid
controller message has a binary form)."""

MAX_REWIND_S: float = 3600.0
"""``rewind.seconds`` (and the REST rewind's): at most an hour back. What a session can reach is
less, its worker's buffer of recent states (``TANDEM_REWIND_BUFFER_S``); beyond it the request
is refused with the range it can reach."""

MAX_EPISODE_INDEX: int = 2**31 - 1
"""An episode index a client names (``rewind.episode``; ``state.episode`` in binary is i32)."""

MAX_CLOSE_REASON_BYTES: int = 123
"""RFC 6455: a close frame's payload is at most 125 bytes, two of them the code."""


def close_reason(text: str) -> str:
    """`text` cut to fit a WebSocket close frame: at most 123 bytes of UTF-8, cut on a character
    boundary (never half a multi-byte character). Characters UTF-8 cannot encode (lone
    surrogates) become ``?``. Every close the server sends goes through this."""
    raw = text.encode("utf-8", "replace")
    if len(raw) <= MAX_CLOSE_REASON_BYTES:
        return raw.decode("utf-8")
    # `raw` is valid UTF-8, so the only thing "ignore" can drop is the character the cut split.
    return raw[:MAX_CLOSE_REASON_BYTES].decode("utf-8", "ignore")


class CloseCode(IntEnum):
    """WebSocket close codes. 1000-1015 are RFC 6455's; 4000-4999 are ours.

    The server's own code sends NORMAL, POLICY_VIOLATION, MESSAGE_TOO_BIG and the 4xxx codes. The
    WebSocket transport (uvicorn + websockets) closes by itself with TRANSPORT_PROTOCOL_ERROR,
    INVALID_DATA, MESSAGE_TOO_BIG (a frame above the transport's hard cap), INTERNAL_ERROR (the
    keep-alive ping went unanswered) and SERVICE_RESTART; ABNORMAL_CLOSURE is never sent, it is
    what a client reports when the TCP connection ended without a close frame.
    """

    NORMAL = 1000
    GOING_AWAY = 1001  # reserved; a server shutting down closes with SERVICE_RESTART
    TRANSPORT_PROTOCOL_ERROR = 1002  # not a valid WebSocket frame (RFC 6455 PROTOCOL_ERROR)
    ABNORMAL_CLOSURE = 1006  # never on the wire: the connection dropped without a close frame
    INVALID_DATA = 1007  # a text frame that is not UTF-8
    POLICY_VIOLATION = 1008  # rate limit exceeded repeatedly
    MESSAGE_TOO_BIG = 1009  # frame above Limits.max_message_bytes (or the transport's hard cap)
    INTERNAL_ERROR = 1011  # also: keep-alive ping unanswered for 3 x ping_interval_s
    SERVICE_RESTART = 1012  # the server is shutting down
    UNSUPPORTED_VERSION = 4000  # hello named a protocol version the server does not speak
    AUTH_FAILED = 4001  # missing or wrong token
    AUTH_TIMEOUT = 4002  # no hello within Limits.hello_timeout_s
    SESSION_NOT_FOUND = 4004  # no such session, or it has ended
    SUPERSEDED = 4009  # another connection resumed this operator seat
    SESSION_FAILED = 4010  # the session's worker crashed; recorded data is kept
    SESSION_ENDED = 4011  # the session ended normally while connected
    PROTOCOL_ERROR = 4012  # too many malformed messages in a row


@dataclass(frozen=True)
class Limits:
    """Protocol limits. The server announces the values in force in ``welcome``."""

    max_message_bytes: int = 64 * 1024
    """A hand message is ~2 KiB as JSON; 64 KiB leaves room for device descriptions."""

    max_messages_per_s: float = 300.0
    """Token-bucket rate per connection. 90 Hz hands x 2 plus intents fit comfortably."""

    burst: int = 120
    """Token-bucket depth: tolerates a client flushing a short backlog after a stall."""

    rate_violations_before_close: int = 3
    """Seconds of continuous violation (drops with no drop-free second between them) before
    closing with POLICY_VIOLATION, counted from the first drop (see server/ws/ratelimit.py)."""

    malformed_before_close: int = 50
    """Consecutive malformed messages before closing with PROTOCOL_ERROR (each one gets an
    error)."""

    stale_input_ms: float = 200.0
    """Operator input older than this (by server receive time) holds the robot still."""

    resume_grace_s: float = 15.0
    """A dropped operator can reconnect with its resume token within this window."""

    hello_timeout_s: float = 5.0
    """Time a new connection has to send hello before AUTH_TIMEOUT."""

    ping_interval_s: float = 5.0
    """WebSocket-level keepalive ping interval."""
