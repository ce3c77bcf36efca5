"""Joining a session: whether an episode is running, read from the state's trigger."""

from __future__ import annotations

import asyncio
from types import SimpleNamespace

import pytest

from clients.sim_operator.runner import _running_episode


class _JoinedClient:
    """Just what `_running_episode` reads: one state, whose control has ``trigger``."""

    def __init__(self, trigger: str | None) -> None:
        self.state = None if trigger is None else SimpleNamespace(
            control=SimpleNamespace(source="hold", trigger=trigger))

    async def next_state(self, timeout: float) -> None:
        return None


@pytest.mark.parametrize(("welcome_episode", "trigger", "running"), [
    (None, None, None),  # no episode has started: the start command starts one
    (0, "episode_end", False),  # between episodes, the arbiter's hold says so
    (0, "manual", True),
    (0, "failure:no_input", True),  # the hold an episode starts in
    (0, None, False),  # no state came at all
])
def test_a_joined_session_is_running_unless_held_between_episodes(
        welcome_episode: int | None, trigger: str | None, running: bool | None) -> None:
    client = _JoinedClient(trigger)
    assert asyncio.run(_running_episode(client, welcome_episode)) is running  # type: ignore[arg-type]
