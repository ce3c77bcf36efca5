"""What the server said, kept the way an operator needs it. No I/O: tested without sockets.

- the **latest** state only (latest-wins: an older state is useless once a newer one is in);
- **events** in order, bounded (oldest dropped and counted past the bound) — episode ends and
  control changes must reach the operator, but a client that never reads them must not grow;
- **errors** the server reported (bounded), and the first *fatal* one;
- **pongs**, matched to the pings waiting for them;
- round trips measured on the client's clock (see :mod:`clients.session.stats`).

Waiters (:meth:`next_state`, :meth:`next_event`) wake when something arrives or when the
connection is gone for good (:meth:`close_with`), so nothing waits forever on a dead client.
"""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import Callable

from clients.session.errors import ClientTimeout, ServerReportedError
from clients.session.stats import ClientStats
from protocol import ErrorMessage, Event, Pong, ServerMessage, State, Welcome


class Inbox:
    def __init__(self, stats: ClientStats, clock: Callable[[], float], *,
                 max_pending_events: int, max_kept_errors: int) -> None:
        if max_pending_events < 1 or max_kept_errors < 1:
            raise ValueError("inbox bounds must be >= 1")
        self.stats = stats
        self._clock = clock
        self._max_events = max_pending_events
        self.state: State | None = None
        self.state_count = 0
        self._state_changed = asyncio.Event()
        self._events: deque[Event] = deque()
        self._event_arrived = asyncio.Event()
        self.errors: deque[ErrorMessage] = deque(maxlen=max_kept_errors)
        self.fatal: ServerReportedError | None = None
        self.welcome: Welcome | None = None
        """A welcome received mid-connection (a server bug, but its token is the newest)."""
        self._pongs: dict[int, asyncio.Future[float]] = {}
        self._last_echo_seq: int | None = None
        self._gone: Exception | None = None

    # ------------------------------------------------------------------ arrivals

    def dispatch(self, message: ServerMessage | None) -> None:
        """File one decoded server message (``None``: an unreadable frame, already logged)."""
        self.stats.received += 1
        if isinstance(message, State):
            self._on_state(message)
        elif isinstance(message, Event):
            self._on_event(message)
        elif isinstance(message, Pong):
            future = self._pongs.get(message.echo_seq)
            if future is not None and not future.done():
                rtt = self._clock() - message.echo_t
                self.stats.ping_rtt.add(rtt)
                future.set_result(rtt)
        elif isinstance(message, ErrorMessage):
            self.stats.server_errors += 1
            self.errors.append(message)
            if message.fatal and self.fatal is None:
                self.fatal = ServerReportedError(message.code, message.message)
        elif isinstance(message, Welcome):
            self.welcome = message

    def _on_state(self, state: State) -> None:
        self.state = state
        self.state_count += 1
        self.stats.states += 1
        fresh_echo = state.echo_seq is not None and state.echo_seq != self._last_echo_seq
        if fresh_echo and state.echo_t is not None:
            # Only the first state that echoes an input measures its round trip; later ones
            # repeat it while no newer input arrived and would inflate the figure.
            self._last_echo_seq = state.echo_seq
            self.stats.input_rtt.add(self._clock() - state.echo_t)
            if state.timing.latency_ms is not None:
                self.stats.server_latency.add(state.timing.latency_ms / 1000.0)
        self._state_changed.set()

    def _on_event(self, event: Event) -> None:
        if len(self._events) >= self._max_events:
            self._events.popleft()
            self.stats.events_dropped += 1
        self._events.append(event)
        self._event_arrived.set()

    def close_with(self, error: Exception) -> None:
        """The connection is gone for good: wake every waiter with ``error``."""
        if self._gone is None:
            self._gone = error
        self._state_changed.set()
        self._event_arrived.set()
        for future in self._pongs.values():
            if not future.done():
                future.set_exception(error)

    def fail_pongs(self, error: Exception) -> None:
        """A connection dropped: its pongs will never come (the state and events stay)."""
        for future in self._pongs.values():
            if not future.done():
                future.set_exception(error)

    # ------------------------------------------------------------------ waiting

    def expect_pong(self, seq: int) -> asyncio.Future[float]:
        future: asyncio.Future[float] = asyncio.get_running_loop().create_future()
        self._pongs[seq] = future
        return future

    def forget_pong(self, seq: int) -> None:
        self._pongs.pop(seq, None)

    async def next_state(self, timeout: float) -> State:
        seen = self.state_count
        deadline = self._clock() + timeout
        while self.state_count <= seen:
            self._raise_if_gone()
            self._state_changed.clear()
            try:
                await asyncio.wait_for(self._state_changed.wait(),
                                       max(0.0, deadline - self._clock()))
            except TimeoutError:
                raise ClientTimeout(f"no state within {timeout} s") from None
        assert self.state is not None
        return self.state

    async def next_event(self, timeout: float | None) -> Event:
        deadline = None if timeout is None else self._clock() + timeout
        while not self._events:
            self._raise_if_gone()
            self._event_arrived.clear()
            remaining = None if deadline is None else max(0.0, deadline - self._clock())
            try:
                await asyncio.wait_for(self._event_arrived.wait(), remaining)
            except TimeoutError:
                raise ClientTimeout(f"no event within {timeout} s") from None
        return self._events.popleft()

    def pop_events(self) -> list[Event]:
        events = list(self._events)
        self._events.clear()
        return events

    def _raise_if_gone(self) -> None:
        if self._gone is not None:
            raise self._gone
        if self.fatal is not None:
            raise self.fatal

