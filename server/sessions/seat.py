"""The operator seat of a session: who is connected, resume tokens and the grace period.

One seat per session. A new authenticated connection takes the seat; if someone holds it, that
connection is closed with SUPERSEDED (a browser reload, or a bridge that reconnected before the old
TCP connection timed out). A connection that offers the current resume token within the grace
period *resumes*: the episode goes on where it was. Every welcome carries a fresh resume token.
"""

from __future__ import annotations

import asyncio
import hmac
import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass

from protocol import CloseCode
from server.ws.connection import OperatorConnection


@dataclass(frozen=True)
class SeatGrant:
    resume_token: str
    resumed: bool
    superseded: OperatorConnection | None


class OperatorSeat:
    def __init__(self, grace_s: float, on_grace_expired: Callable[[], None]) -> None:
        self.grace_s = grace_s
        self._on_grace_expired = on_grace_expired
        self.connection: OperatorConnection | None = None
        self._resume_token: str | None = None
        self._resume_deadline: float | None = None  # set while nobody is connected
        self._grace_timer: asyncio.TimerHandle | None = None
        self.connections_total = 0
        self.resumes_total = 0

    def resume_token_valid(self, offered: str | None) -> bool:
        if offered is None or self._resume_token is None:
            return False
        if not hmac.compare_digest(offered.encode(), self._resume_token.encode()):
            return False
        return self.connection is not None or (
            self._resume_deadline is not None and time.monotonic() <= self._resume_deadline
        )

    def attach(self, connection: OperatorConnection, offered_resume_token: str | None) -> SeatGrant:
        resumed = self.resume_token_valid(offered_resume_token)
        superseded = self.connection
        if superseded is not None:
            superseded.close(CloseCode.SUPERSEDED, "another connection took this operator seat")
        self._cancel_grace()
        self.connection = connection
        self._resume_token = secrets.token_urlsafe(24)
        self._resume_deadline = None
        self.connections_total += 1
        self.resumes_total += int(resumed)
        return SeatGrant(self._resume_token, resumed, superseded)

    def detach(self, connection: OperatorConnection) -> bool:
        """Free the seat if `connection` holds it; starts the grace period. True if it held it."""
        if self.connection is not connection:
            return False
        self.connection = None
        if self._resume_token is not None:
            self._resume_deadline = time.monotonic() + self.grace_s
            self._grace_timer = asyncio.get_running_loop().call_later(self.grace_s, self._expire)
        return True

    def close_all(self, code: int, reason: str) -> None:
        """The session is over: close the holder and stop accepting resumes."""
        self._cancel_grace()
        self._resume_token = None
        if self.connection is not None:
            self.connection.close(code, reason)

    def _expire(self) -> None:
        self._grace_timer = None
        self._resume_token = None
        self._resume_deadline = None
        self._on_grace_expired()

    def _cancel_grace(self) -> None:
        if self._grace_timer is not None:
            self._grace_timer.cancel()
            self._grace_timer = None
