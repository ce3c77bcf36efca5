"""Every limit of the protocol, named, defaulted and documented in one place."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class CloseCode(IntEnum):
    """WebSocket close codes the server uses. 1000-1011 are RFC 6455's; 4000-4999 are ours."""

    NORMAL = 1000
    GOING_AWAY = 1001  # server shutting down
    POLICY_VIOLATION = 1008  # rate limit exceeded repeatedly
    MESSAGE_TOO_BIG = 1009  # frame above Limits.max_message_bytes
    INTERNAL_ERROR = 1011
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
    """Seconds with the bucket exhausted before closing with POLICY_VIOLATION."""

    malformed_before_close: int = 50
    """Consecutive malformed messages before closing with PROTOCOL_ERROR (each one gets an error)."""

    stale_input_ms: float = 200.0
    """Operator input older than this (by server receive time) holds the robot still."""

    resume_grace_s: float = 15.0
    """A dropped operator can reconnect with its resume token within this window."""

    hello_timeout_s: float = 5.0
    """Time a new connection has to send hello before AUTH_TIMEOUT."""

    ping_interval_s: float = 5.0
    """WebSocket-level keepalive ping interval."""
