"""The copilot operator's watching of the hand policy (``state.hand.phase``), without a server."""

from __future__ import annotations

import asyncio
from types import SimpleNamespace
from typing import Any

import pytest

from clients.sim_operator.copilot import CopilotHabits, seen_phase, wait_for_phase
from clients.sim_operator.errors import SimOperatorError
from protocol.vocabulary import HandPhase


class _Watching:
    """The part of `OperatorRuntime` the watching reads: a clock, ticks, the seen state."""

    def __init__(self, phases: list[str | None], period_s: float = 0.05) -> None:
        self.phases, self.period_s, self.now, self.ticks = phases, period_s, 0.0, 0

    def clock(self) -> float:
        return self.now

    async def tick(self) -> None:
        self.ticks += 1
        self.now += self.period_s

    def seen(self) -> Any:
        phase = self.phases[min(self.ticks, len(self.phases) - 1)]
        hand = None if phase is None else SimpleNamespace(phase=phase)
        return SimpleNamespace(state=SimpleNamespace(hand=hand))


def test_the_phase_is_what_the_state_shows_and_none_without_a_hand_policy() -> None:
    holding: Any = _Watching(["holding"])
    teleop: Any = _Watching([None])
    assert seen_phase(holding) is HandPhase.HOLDING
    assert seen_phase(teleop) is None


def test_waiting_returns_the_phase_once_seen_or_none_after_the_timeout() -> None:
    closing: Any = _Watching(["open", "open", "closing", "holding"])
    found = asyncio.run(wait_for_phase(closing, (HandPhase.CLOSING, HandPhase.HOLDING), 1.0))
    assert found is HandPhase.CLOSING and closing.ticks == 2
    never: Any = _Watching(["open"])
    assert asyncio.run(wait_for_phase(never, (HandPhase.HOLDING,), 0.5)) is None
    assert never.now == pytest.approx(0.55)  # it watched for the whole timeout, then gave up


def test_waiting_times_must_be_positive() -> None:
    assert CopilotHabits().close_wait_s > 0
    with pytest.raises(SimOperatorError, match="copilot waiting times"):
        CopilotHabits(release_answer_s=0.0)
