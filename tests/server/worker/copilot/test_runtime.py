"""SessionRuntime in ``copilot`` with the real simulator and the shipped hand policy, driven by
operator samples: the operator's controller carries the palm down onto the object in the top
cage grip copilot operators use (`sim.scripted.grasps.ability_cage_grasp`, along
`tests.server.worker.pose_operator`'s approach); the hand closes once it is at the object,
grasps, holds while the arm lifts, and opens on the operator's release (trigger click, or
``hand_back``)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from policies.hand.interface import HandPhase
from protocol import ControlSource, HandStatus, Limits
from server.arbiter import ControlState, Signal
from server.worker.build import build_runtime
from server.worker.copilot.proximity import NEAR_M
from server.worker.events import EpisodeStarted
from server.worker.mailbox import MailboxBatch
from server.worker.messages import Command, OperatorIntent, OperatorPresence, WorkerConfig
from server.worker.modes import CopilotMode
from server.worker.runtime import SessionRuntime
from server.worker.teleop import TeleopMapper
from sim.contact_forces import FingertipForces
from sim.hand_sensing import HandSensing
from sim.scripted.grasps import Grasp, ability_cage_grasp
from sim.scripted.hand_trial import object_in_hand
from sim.scripted.motion import pose7_to_matrix
from sim.workcell import Workcell
from storage.recording import read_episode, read_events
from tests.server.worker.pose_operator import PoseOperator, approach, lifted, segment
from tests.server.worker.session_io import Collector, Operator

CYLINDER = 5  # pick_place seed 5: a cylinder
LOW_SPHERE = 7  # seed 7: a low sphere


class Copilot:
    """One copilot session's runtime with a scripted operator."""

    def __init__(self, workcell: Workcell, seed: int, hand_policy: str = "learned",
                 recordings: Path | None = None) -> None:
        self.workcell = workcell
        self.outlet = Collector()
        config = WorkerConfig(session_id="copilot", task="pick_place", robot="xarm7_ability",
                              mode="copilot", seed=seed, limits=Limits(),
                              episode_time_limit_s=60.0,
                              recordings_dir=str(recordings) if recordings else None,
                              record_points=0, hand_policy=hand_policy)
        mapper = TeleopMapper(workcell.spec, 1.0 / workcell.control_hz)
        self.runtime: SessionRuntime = build_runtime(config, workcell, mapper, self.outlet)
        self.runtime.tick(MailboxBatch(None, presence=[OperatorPresence(True, connection_id=1)],
                                       commands=[Command("start", 1)]))
        obs = self.runtime.scene.obs
        self.operator = Operator()
        self.hand_operator = PoseOperator(self.operator, pose7_to_matrix(obs.ee_pose))
        self.grasp: Grasp = ability_cage_grasp(workcell.env.target_spec,
                                               pose7_to_matrix(obs.objects[obs.target_object]))
        self.palm = pose7_to_matrix(obs.ee_pose)

    @property
    def mode(self) -> CopilotMode:
        mode = self.runtime.mode
        assert isinstance(mode, CopilotMode)
        return mode

    @property
    def state(self) -> ControlState:
        return self.runtime.control.state

    def move(self, palm: np.ndarray, *, trigger: float = 0.0,
             intents: list[OperatorIntent] | None = None) -> None:
        self.palm = palm
        self.runtime.tick(MailboxBatch(self.hand_operator.sample(palm, trigger=trigger),
                                       intents=intents or []))

    def stay(self, steps: int, *, trigger: float = 0.0,
             intents: list[OperatorIntent] | None = None) -> None:
        for _ in range(steps):
            self.move(self.palm, trigger=trigger, intents=intents)

    def signals(self) -> list[tuple[Signal, ControlState]]:
        return [(c.signal, c.state) for c in self.outlet.controls()]

    def hand_shown(self) -> HandStatus:
        """What the latest state message shows the operator of the hand."""
        hand = self.outlet.last_state().hand
        assert hand is not None
        return hand


@pytest.mark.parametrize("seed", [CYLINDER, LOW_SPHERE])
def test_the_hand_closes_at_the_object_grips_while_carried_and_opens_on_a_trigger_click(
        pick_place: Workcell, seed: int) -> None:
    session = Copilot(pick_place, seed)
    path = list(approach(session.palm, session.grasp))
    closed_at = None
    for i, palm in enumerate(path):
        session.move(palm)
        if closed_at is None and session.state == ControlState.HAND_POLICY:
            closed_at = i
            distance = session.mode.hand.proximity.distance_m
            assert distance is not None and distance < NEAR_M
    # At the object, not on the way: within the last approach segment (25 steps, settle in).
    assert closed_at is not None and closed_at >= len(path) - 25
    assert session.signals()[-1] == (Signal.HAND_AT_OBJECT, ControlState.HAND_POLICY)
    session.stay(40)  # at most `max_closing_steps` closing
    assert session.mode.hand.phase is HandPhase.HOLDING
    for palm in segment(session.grasp.ee_pose, lifted(session.grasp.ee_pose), 25, settle=10):
        session.move(palm)  # the operator carries; the hand policy keeps gripping
    assert object_in_hand(pick_place)
    last = session.mode.hand.last
    assert last is not None and last.grip_force > 1.0
    assert session.runtime.control.source == "human"
    # The operator sees that the hand is the policy's, holding, and how hard it grips.
    shown = session.hand_shown()
    assert (shown.source, shown.phase) == (ControlSource.POLICY_HAND, HandPhase.HOLDING)
    assert shown.grip_force == pytest.approx(last.grip_force)
    session.stay(3, trigger=1.0)  # the operator presses the trigger ...
    assert session.state == ControlState.HAND_POLICY
    session.stay(1, trigger=0.0)  # ... and lets go: the release
    assert session.signals()[-1] == (Signal.HAND_RELEASED, ControlState.HUMAN)
    assert session.hand_shown().phase == HandPhase.RELEASING
    session.stay(25, trigger=0.0)
    assert session.mode.hand.phase is HandPhase.OPEN and not object_in_hand(pick_place)
    assert session.hand_shown().phase == HandPhase.OPEN
    # Released next to nothing but air: the trigger re-arms only once the hand is far away.
    assert session.signals()[-1] == (Signal.HAND_RELEASED, ControlState.HUMAN)


def test_request_grasp_closes_anywhere_and_hand_back_opens(pick_place: Workcell) -> None:
    session = Copilot(pick_place, CYLINDER, hand_policy="force-controller")
    session.stay(3)
    session.stay(1, intents=[session.operator.intent("request_grasp")])
    assert session.state == ControlState.HAND_POLICY
    assert session.mode.hand.phase is HandPhase.CLOSING
    session.stay(5, trigger=1.0)  # the trigger pressed but not let go: no release
    assert session.state == ControlState.HAND_POLICY
    session.stay(1, trigger=1.0, intents=[session.operator.intent("hand_back")])
    assert session.state == ControlState.HUMAN
    assert session.mode.hand.phase is HandPhase.RELEASING
    assert [s for s, _ in session.signals()] == [Signal.INPUT_FRESH, Signal.GRASP_REQUESTED,
                                                 Signal.HAND_RELEASED]


def test_input_loss_stops_the_arm_but_not_the_grip(pick_place: Workcell) -> None:
    session = Copilot(pick_place, CYLINDER)
    session.stay(2)
    session.stay(1, intents=[session.operator.intent("request_grasp")])
    stale = session.hand_operator.sample(session.palm)
    stale = type(stale)(stale.message, stale.received_at - 1.0)  # older than stale_input_ms
    for _ in range(5):
        session.runtime.tick(MailboxBatch(stale))
    assert session.state == ControlState.HAND_POLICY_HOLD
    assert session.runtime.control.trigger == "failure:stale_input"
    assert session.mode.hand.phase in (HandPhase.CLOSING, HandPhase.HOLDING)  # still gripping
    session.stay(1)
    assert session.state == ControlState.HAND_POLICY


def test_a_recorded_copilot_episode_names_each_parts_source_and_a_glitchs_reason(
        pick_place: Workcell, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    session = Copilot(pick_place, CYLINDER, recordings=tmp_path)
    for palm in approach(session.palm, session.grasp):
        session.move(palm)
    session.stay(10)
    sensor = session.mode.hand._sensor
    assert sensor is not None
    real = sensor.read
    reason = "non-finite contact force on index_L2"

    def glitch() -> HandSensing:  # what `sim.contact_forces` reports for a NaN impulse
        reading = real()
        return replace(reading, tips=FingertipForces.invalid(reading.tips.links, reason))

    monkeypatch.setattr(sensor, "read", glitch)
    episode = session.runtime.lifecycle.episode
    assert episode is not None
    held_at = episode.steps
    session.stay(2)
    monkeypatch.setattr(sensor, "read", real)
    session.stay(3)
    session.runtime.tick(MailboxBatch(None, commands=[Command("end", 9)]))
    session.runtime.join_recordings()
    (started,) = session.outlet.events(EpisodeStarted)
    assert started.recording is not None
    _, read, _ = read_episode(started.recording)
    steps = list(read)
    assert {(s.control_source, s.arm_source, s.hand_source) for s in steps} == {
        ("hold", "hold", "policy:hand"), ("human", "human", "policy:hand")}
    assert all((s.policy_version or "").startswith("hand@shipped+") for s in steps)
    glitched = [s.episode_step for s in steps if s.hand_reason is not None]
    assert glitched == [held_at, held_at + 1]
    assert steps[held_at].hand_reason == f"held the last command: {reason}"
    np.testing.assert_array_equal(steps[held_at].action[7:], steps[held_at - 1].action[7:])
    # The recording's control events name the parts too, and the grasp's signal.
    payloads = [e.payload for e in read_events(started.recording, kind="control")]
    grip = next(p for p in payloads if p["signal"] == "hand_at_object")
    assert (grip["source"], grip["arm_source"], grip["hand_source"], grip["state"]) == (
        "human", "human", "policy:hand", "human+policy:hand")
