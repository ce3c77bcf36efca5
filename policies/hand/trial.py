"""One tactile trial: the scripted arm brings the hand to an object, a hand policy grasps it, the
arm lifts, holds still and then shakes; did the object stay in the hand?

The arm's script is `sim.scripted.hand_trial`; this module wires a `HandPolicy` to it, step by
step, exactly as a copilot session wires the operator's arm to the policy's hand: the policy
senses the hand (`sim.hand_sensing`) after every step and returns the hand targets for the next.
`approach` is where the arm brings the hand (`sim.scripted.hand_trial.APPROACHES`: the
scripted grasp pose, or the top cage grip operators use); `sensing_filter` changes what the
policy senses (the test's no-force condition zeroes the fingertip forces); `record` keeps every
step, which the data generator turns into training sequences.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from policies.hand.interface import HandPhase, HandPolicy
from sim.contact_forces import FingertipForces
from sim.errors import NonFiniteStateError
from sim.hand_sensing import HandSensing, HandSensor
from sim.scripted.hand_trial import (
    GraspSource,
    HandTrialScript,
    Shake,
    TrialTiming,
    object_in_hand,
)
from sim.workcell import Workcell

SensingFilter = Callable[[HandSensing], HandSensing]


def without_forces(sensing: HandSensing) -> HandSensing:
    """`sensing` with every fingertip force zeroed (a hand without touch); validity is kept."""
    tips = sensing.tips
    zero = FingertipForces(tips.links, np.zeros_like(tips.vectors), tips.valid, tips.reason)
    return replace(sensing, tips=zero)


@dataclass
class TrialSteps:
    """Every step of a trial as the policy saw it (arrays indexed by step)."""

    q: list[np.ndarray] = field(default_factory=list)
    qd: list[np.ndarray] = field(default_factory=list)
    effort: list[np.ndarray] = field(default_factory=list)
    tip_forces: list[np.ndarray] = field(default_factory=list)
    targets: list[np.ndarray] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)
    arm_phase: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class TrialResult:
    """The outcome of one trial."""

    object_id: str
    seed: int
    held_after_hold: bool  # still in the hand after the still hold (the test's first stage)
    held_at_end: bool  # ... and after the shake: the trial's success
    closing_steps: int  # from the trigger until the policy said it was holding
    mean_grip_force: float  # N, sum over fingertips, mean over the still hold
    held_commands: int  # steps the policy held its last command (unusable sensing)
    failure: str | None = None  # a simulator failure that ended the trial early
    steps: TrialSteps | None = None


def run_trial(workcell: Workcell, policy: HandPolicy, seed: int, object_id: str, *,
              timing: TrialTiming | None = None, shake: Shake | None = None,
              sensing_filter: SensingFilter | None = None, record: bool = False,
              approach: str | GraspSource = "scripted") -> TrialResult:
    """One trial of `policy` on `object_id` (the scene, the shake and a cage grip's jitter drawn
    from `seed`), the hand brought to the object by `approach` (a name in `APPROACHES`, or a
    `GraspSource`)."""
    obs = workcell.reset(seed, {"object_id": object_id})
    script = HandTrialScript(workcell, timing or TrialTiming(), shake or Shake(), seed,
                             approach=approach)
    sensor = HandSensor(workcell.env, workcell.robot)
    command = script.act(obs)
    policy.reset(command.preshape)
    log = TrialSteps() if record else None
    held_after_hold = False
    closing_steps = 0
    grip: list[float] = []
    held_commands = 0
    failure = None
    while True:
        if command.grasp and policy.phase is HandPhase.OPEN:
            policy.grasp()
        sensing = sensor.read()
        if sensing_filter is not None:
            sensing = sensing_filter(sensing)
        hand = policy.step(sensing)
        held_commands += hand.reason is not None
        closing_steps += hand.phase is HandPhase.CLOSING
        if command.phase == "hold":
            grip.append(hand.grip_force)
        if log is not None:
            _log_step(log, sensing, hand.targets, hand.phase, command.phase)
        try:
            obs = workcell.step(np.concatenate([command.arm, hand.targets]))
        except NonFiniteStateError as exc:
            failure = str(exc)
            break
        previous = command.phase
        command = script.act(obs)
        if previous == "hold" and command.phase != "hold":
            held_after_hold = object_in_hand(workcell)
        if script.done:
            break
    held_at_end = failure is None and held_after_hold and object_in_hand(workcell)
    return TrialResult(object_id, seed, held_after_hold, held_at_end, closing_steps,
                       float(np.mean(grip)) if grip else 0.0, held_commands, failure, log)


def _log_step(log: TrialSteps, sensing: HandSensing, targets: np.ndarray, phase: HandPhase,
              arm_phase: str) -> None:
    log.q.append(sensing.q.copy())
    log.qd.append(sensing.qd.copy())
    log.effort.append(sensing.effort.copy())
    log.tip_forces.append(sensing.tip_forces.copy())
    log.targets.append(np.asarray(targets, dtype=np.float64).copy())
    log.phase.append(str(phase))
    log.arm_phase.append(arm_phase)
