"""The client's inbox without sockets: latest-wins state, bounded events, pongs, waking waiters."""

from __future__ import annotations

import asyncio

import pytest

from clients.session import ClientTimeout, ConnectionLost, ServerReportedError
from clients.session.inbox import Inbox
from clients.session.stats import ClientStats
from protocol import ErrorMessage, Event, Pong, State


class SettableClock:
    """A settable clock (the inbox only differences it)."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _state(step: int, echo_seq: int | None = None, echo_t: float | None = None,
           latency_ms: float | None = None) -> State:
    return State(seq=step, t=0.0, step=step, episode=0, sim_time=0.0, qpos=[0.0],
                 ee_pose={"p": [0.0, 0.0, 0.0]}, objects={},
                 control={"source": "human", "trigger": "manual"},
                 timing={"loop_overruns": 0, "latency_ms": latency_ms},
                 echo_seq=echo_seq, echo_t=echo_t)


def _inbox(clock: SettableClock, events: int = 3) -> Inbox:
    return Inbox(ClientStats.empty(), clock, max_pending_events=events, max_kept_errors=2)


def test_latest_state_wins_and_each_echo_is_timed_once() -> None:
    clock = SettableClock()
    inbox = _inbox(clock)
    inbox.dispatch(_state(1, echo_seq=7, echo_t=99.97, latency_ms=12.0))
    clock.now = 100.05
    inbox.dispatch(_state(2, echo_seq=7, echo_t=99.97))  # same input echoed again: not re-timed
    inbox.dispatch(_state(3, echo_seq=8, echo_t=100.01))
    assert inbox.state is not None and inbox.state.step == 3 and inbox.state_count == 3
    assert inbox.stats.input_rtt.values() == pytest.approx([0.03, 0.04])
    assert inbox.stats.server_latency.values() == pytest.approx([0.012])


def test_events_are_kept_in_order_and_bounded() -> None:
    inbox = _inbox(SettableClock(), events=3)
    for k in range(5):
        inbox.dispatch(Event(seq=k, t=0.0, kind=f"e{k}"))
    assert [e.kind for e in inbox.pop_events()] == ["e2", "e3", "e4"]
    assert inbox.stats.events_dropped == 2 and inbox.pop_events() == []


def test_errors_are_bounded_and_a_fatal_one_is_remembered() -> None:
    inbox = _inbox(SettableClock())
    for k in range(3):
        inbox.dispatch(ErrorMessage(seq=k, t=0.0, code="invalid", message=str(k)))
    assert [e.message for e in inbox.errors] == ["1", "2"] and inbox.stats.server_errors == 3
    inbox.dispatch(ErrorMessage(seq=9, t=0.0, code="session_failed", message="x", fatal=True))
    assert isinstance(inbox.fatal, ServerReportedError) and inbox.fatal.code == "session_failed"


def test_waiters_wake_on_arrival_timeout_and_loss() -> None:
    async def scenario() -> None:
        clock = SettableClock()
        inbox = _inbox(clock)
        waiting = asyncio.ensure_future(inbox.next_event(timeout=None))
        await asyncio.sleep(0)
        inbox.dispatch(Event(seq=0, t=0.0, kind="episode_start"))
        assert (await waiting).kind == "episode_start"
        state_waiter = asyncio.ensure_future(inbox.next_state(timeout=5.0))
        await asyncio.sleep(0)
        inbox.dispatch(_state(1))
        assert (await state_waiter).step == 1
        with pytest.raises(ClientTimeout):
            await inbox.next_state(timeout=0.01)
        pong = inbox.expect_pong(4)
        clock.now += 0.002
        inbox.dispatch(Pong(seq=0, t=0.0, echo_seq=4, echo_t=100.0))
        assert await pong == pytest.approx(0.002)
        lost = asyncio.ensure_future(inbox.next_event(timeout=None))
        other_pong = inbox.expect_pong(5)
        await asyncio.sleep(0)
        inbox.close_with(ConnectionLost("gone"))
        with pytest.raises(ConnectionLost):
            await lost
        with pytest.raises(ConnectionLost):
            await other_pong
        with pytest.raises(ConnectionLost):
            await inbox.next_state(timeout=1.0)

    asyncio.run(scenario())


def test_bounds_must_be_positive() -> None:
    with pytest.raises(ValueError):
        Inbox(ClientStats.empty(), SettableClock(), max_pending_events=0, max_kept_errors=1)
