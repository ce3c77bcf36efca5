"""The delayed view: the operator acts on what the scene looked like a reaction time ago."""

import pytest

from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.perception import DelayedView
from protocol import State


def _state(step: int, episode: int | None = 0, x: float = 0.0) -> State:
    return State(
        seq=step, t=0.0, step=step, episode=episode, sim_time=step * 0.05, qpos=[0.0],
        ee_pose={"p": [x, 0.0, 0.3], "q": [1.0, 0.0, 0.0, 0.0]},
        objects={"box": {"p": [0.4, 0.1, 0.01]}}, control={"source": "human", "trigger": "manual"},
        timing={"loop_overruns": 0},
    )


def test_seen_is_late_by_the_reaction_delay() -> None:
    view = DelayedView(delay_s=0.2)
    with pytest.raises(SimOperatorError):
        view.seen(0.0)
    for k in range(10):
        view.record(_state(k, x=k / 100), now=k * 0.05)
    # At t = 0.45 the operator sees the state that arrived at or before t = 0.25 (step 5).
    assert view.seen(0.45).state.step == 5
    assert view.latest().state.step == 9
    assert view.seen(0.0).state.step == 0  # nothing that old: the oldest there is
    assert view.seen(0.45).ee.position[0] == pytest.approx(0.05)
    assert view.seen(0.45).object("box").position[2] == pytest.approx(0.01)
    with pytest.raises(SimOperatorError):
        view.seen(0.45).object("nothing")


def test_same_state_twice_is_recorded_once_and_history_is_bounded() -> None:
    view = DelayedView(delay_s=0.1, horizon_s=0.5)
    state = _state(0)
    view.record(state, 0.0)
    view.record(state, 0.05)
    for k in range(1, 100):
        view.record(_state(k), k * 0.05)
    assert view.seen(100.0).state.step == 99
    assert view.seen(0.0).state.step >= 85  # older ones fell out of the horizon


def test_after_a_reset_only_the_new_episode_is_seen() -> None:
    view = DelayedView(delay_s=0.0)
    view.record(_state(50, episode=0), 0.0)
    view.clear(episode=1)
    view.record(_state(51, episode=0), 0.1)  # a late state of the old scene
    with pytest.raises(SimOperatorError):
        view.latest()
    view.record(_state(0, episode=1), 0.2)
    assert view.latest().state.episode == 1 and view.episode == 1


def test_bad_delays_are_refused() -> None:
    with pytest.raises(SimOperatorError):
        DelayedView(delay_s=-0.1)
    with pytest.raises(SimOperatorError):
        DelayedView(delay_s=1.0, horizon_s=0.5)
