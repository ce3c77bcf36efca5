"""The task policy's grasp hand-over: when it hands over (closure near the object, once per
opening of the hand, a few times an episode), when it lets a held grasp go, and a real rollout
in which the grasp policy grasps and the task policy carries."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import pytest

from policies.errors import PolicyInputError
from policies.task.grasp_handoff import HandoffConfig, HandoffRule
from tests.policies.task.tiny_data import SPEC, observation_of, tiny_demonstrations

if TYPE_CHECKING:
    from sim.workcell import Observation


@pytest.mark.parametrize("bad", [dict(closure=0.0), dict(release_closure=1.0),
                                 dict(release_openness=-0.1), dict(reach_m=0.0),
                                 dict(max_attempts=-1), dict(samples=0),
                                 dict(regrasp_reach_m=-0.1)])
def test_a_config_out_of_range_is_refused(bad: dict[str, float]) -> None:
    with pytest.raises(PolicyInputError):
        HandoffConfig(**bad)  # type: ignore[arg-type]


def _palm_and_cloud(distance: float) -> tuple[Observation, np.ndarray]:
    obs = observation_of(tiny_demonstrations(1)[0].frames[0])
    palm = np.asarray(obs.ee_pose[:3])
    cloud = palm + np.array([[distance, 0.0, 0.0], [distance + 0.02, 0.01, 0.0]])
    return obs, cloud


def test_it_hands_over_near_the_object_once_per_opening_and_at_most_max_attempts() -> None:
    rule = HandoffRule(SPEC, HandoffConfig(max_attempts=2))
    obs, near = _palm_and_cloud(0.05)
    _, far = _palm_and_cloud(0.30)
    looked: list[int] = []

    def look(cloud: np.ndarray) -> Callable[[], np.ndarray]:
        def seen() -> np.ndarray:
            looked.append(1)
            return cloud
        return seen

    assert not rule.wants_grasp(obs, look(near), 0.3)  # not asking to close
    assert not rule.wants_grasp(obs, look(near), None)  # no closure head
    assert looked == []  # the cloud is only looked at when it matters
    assert not rule.wants_grasp(obs, look(far), 0.9)  # asking, but the object is out of reach
    assert not rule.wants_grasp(obs, lambda: None, 0.9)  # never seen
    assert rule.wants_grasp(obs, look(near), 0.9) and rule.attempts == 1
    assert not rule.wants_grasp(obs, look(near), 0.9)  # the hand has not opened since
    assert not rule.wants_grasp(obs, look(near), 0.2)  # it opens: armed again
    assert rule.wants_grasp(obs, look(near), 0.9) and rule.attempts == 2
    rule.wants_grasp(obs, look(near), 0.2)
    assert not rule.wants_grasp(obs, look(near), 0.9)  # no attempts left this episode
    rule.reset()
    assert rule.wants_grasp(obs, look(near), 0.9) and rule.attempts == 1


def test_after_a_grasp_that_failed_it_hands_over_again_at_once_while_the_palm_is_near() -> None:
    rule = HandoffRule(SPEC, HandoffConfig(max_attempts=3, regrasp_reach_m=0.25))
    obs, near = _palm_and_cloud(0.05)
    _, beside = _palm_and_cloud(0.20)  # where a failed lift leaves the palm
    _, far = _palm_and_cloud(0.40)
    assert rule.wants_grasp(obs, lambda: near, 0.9) and rule.attempts == 1
    rule.grasp_failed()
    # At once, with the hand open (the closure head says nothing of a grasp) and 20 cm off.
    assert rule.wants_grasp(obs, lambda: beside, 0.0) and rule.attempts == 2
    assert not rule.wants_grasp(obs, lambda: beside, 0.0)  # once per failure
    rule.grasp_failed()
    assert not rule.wants_grasp(obs, lambda: far, 0.0)  # too far: the task policy goes on
    assert not rule.wants_grasp(obs, lambda: beside, 0.0)  # ... and the chance has passed
    rule.grasp_failed()
    assert rule.wants_grasp(obs, lambda: beside, 0.0) and rule.attempts == 3
    rule.grasp_failed()
    assert not rule.wants_grasp(obs, lambda: near, 0.9)  # no attempts left
    rule.grasp_failed()
    rule.reset()
    assert not rule.wants_grasp(obs, lambda: beside, 0.0)  # a failure ends with its episode
    assert rule.attempts == 0


def test_a_held_grasp_is_let_go_when_the_policy_opens_its_hand() -> None:
    rule = HandoffRule(SPEC)
    rest = np.asarray(SPEC.rest_hand_q, dtype=np.float64)
    held = rest.copy()
    held[1:5] += 1.5  # four fingers flexed; thumb joints as at rest
    assert rule.openness(held, held) == pytest.approx(1.0)
    assert rule.openness(rest, held) == pytest.approx(0.0)
    assert rule.openness(rest + (held - rest) * 0.5, held) == pytest.approx(0.5)
    assert rule.openness(rest, rest) == 1.0  # nothing flexed: nothing to judge, holds
    # Holding on while the proposed hand stays closed and the closure head says closed ...
    assert not rule.wants_release(held, held, 0.9)
    # ... letting go when either says open.
    assert rule.wants_release(held, held, 0.2)
    assert rule.wants_release(rest + (held - rest) * 0.5, held, 0.9)


@pytest.mark.slow
def test_in_a_rollout_the_grasp_policy_grasps_and_the_task_policy_carries_and_releases(
        workcell) -> None:
    from policies.task.evaluation import rollout
    from policies.task.grasp_handoff import load_grasp_handoff
    from policies.task.policy import TaskPolicy

    policy = TaskPolicy.load()
    handoff = load_grasp_handoff(None, "xarm7_ability")
    cell = workcell("pick_place")
    seed = 21013  # a tuning seed (never a report seed: docs/benchmarks.md)
    first = rollout(cell, policy, seed, handoff=handoff)
    events = [e.split(":", 1)[1] for e in first.handoff_events]
    assert events == ["grasp_started", "grasp_succeeded", "released"], first
    assert first.success and first.grasp_steps > 20
    started, succeeded = (int(e.split(":")[0]) for e in first.handoff_events[:2])
    assert first.grasp_steps == succeeded - started
    # Seeded per episode: the same seed gives the same rollout.
    again = rollout(cell, policy, seed, handoff=handoff)
    assert (again.handoff_events, again.steps) == (first.handoff_events, first.steps)
    assert first.as_dict()["handoff_events"] == first.handoff_events
