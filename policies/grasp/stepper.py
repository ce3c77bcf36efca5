"""`GraspRun`: one grasp of a `GraspExecutor`'s plan, carried out one control tick at a time.

There is one grasp motion and two drivers of it: `GraspExecutor.execute` (grasp evaluation, Table
II, grasp synthesis) runs it to the end in a blocking loop, and the session's stepped grasp
(`server.worker.assist.grasp_controller.SteppedGrasp`) asks for one action per session loop tick,
so the operator can take over at any tick. Both drive a `GraspRun`, so what Table II measures is
what a session does.

The run adds closed-loop arrival to the executor's open-loop `plan`: the last target of a phase in
`ExecutorConfig.arrival_phases` is repeated until the palm measured in the observation the run is
given has arrived there (`GraspExecutor.arrived`), for at most `max_arrival_steps` extra ticks.

A tick is cheap: one target of a lazily generated plan (one pose interpolation), at most one
arrival check and one differential-IK step. Nothing is planned ahead at construction, so starting
a run in the middle of a session tick costs no more than a tick.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np

from policies.errors import PolicyInputError
from policies.geometry import pose7_to_matrix

if TYPE_CHECKING:
    from policies.grasp.executor import GraspExecutor, GraspOutcome, GraspTarget
    from policies.grasp.hand_pose import HandPose
    from sim.teleop.ik import ArmIK
    from sim.workcell import Observation

PHASES = ("transit", "approach", "close", "lift")


class GraspRun:
    """One grasp from the observation `start` on; call `action` (or `next_target`) once per tick
    with the observation the tick acts on, until it returns None, then `judge`."""

    def __init__(self, executor: GraspExecutor, grasp: HandPose, start: Observation,
                 target_object: str, *, from_pregrasp: bool = False,
                 ik: ArmIK | None = None) -> None:
        if target_object not in start.objects:
            raise PolicyInputError(f"target object {target_object!r} is not in the observation")
        self.executor = executor
        self.config = executor.config
        self.ik = ik if ik is not None else executor.ik
        self.target_object = target_object
        self.start_z = float(start.objects[target_object][2])
        self.command = np.asarray(start.arm_q, dtype=np.float64).copy()  # the last arm command
        self.steps = 0  # ticks carried out (a target counts once the next observation arrives)
        self.phase_steps = dict.fromkeys(PHASES, 0)
        start_hand = np.array(start.hand_q, dtype=np.float64)  # a copy: the plan is lazy
        self._plan: Iterator[GraspTarget] = executor.plan(
            grasp, pose7_to_matrix(start.ee_pose), start_hand, from_pregrasp)
        # One target of look-ahead: whether a target ends its phase decides an arrival hold.
        self._upcoming: GraspTarget | None = next(self._plan, None)
        self.phase = self._upcoming.phase if self._upcoming is not None else PHASES[-1]
        self._holding: GraspTarget | None = None  # a phase's end pose, waiting for the palm
        self._holds = 0
        self._issued: GraspTarget | None = None  # the target of the tick now being carried out

    def next_target(self, obs: Observation) -> GraspTarget | None:
        """The target for the tick that acts on `obs`, or None once the grasp is over. `obs` is
        the observation after the previous target was carried out."""
        self._count_carried_out()
        target = self._arrival_hold(obs)
        if target is None:
            target = self._upcoming
            if target is None:
                return None
            self._upcoming = next(self._plan, None)
            if (self._upcoming is not None and self._upcoming.phase != target.phase
                    and target.phase in self.config.arrival_phases):
                self._holding, self._holds = target, 0
        self._issued = target
        self.phase = target.phase
        return target

    def action(self, obs: Observation) -> np.ndarray | None:
        """The action (arm joint targets, hand joint targets) for the tick that acts on `obs`,
        or None once the grasp is over: one `next_target` and one IK step towards its palm.
        Raises the IK's `SimError` when it finds no solution."""
        target = self.next_target(obs)
        if target is None:
            return None
        # `ik_from_measured`: IK from where the arm is, as teleoperation does; otherwise from
        # the last command (the arm's own lag then does not slow the plan down).
        seed = obs.arm_q if self.config.ik_from_measured else self.command
        self.command = self.ik.step(seed, target.palm, self.executor.dt)
        return np.concatenate([self.command, target.hand])

    def judge(self, obs: Observation) -> GraspOutcome:
        """Whether the object in `obs` was lifted (`GraspExecutor.judge`), with this run's
        tick counts; `obs` is the observation after the last tick."""
        self._count_carried_out()
        return self.executor.judge(obs, self.target_object, self.start_z, self.steps,
                                   self.phase_steps)

    def _count_carried_out(self) -> None:
        if self._issued is not None:
            self.steps += 1
            self.phase_steps[self._issued.phase] += 1
            self._issued = None

    def _arrival_hold(self, obs: Observation) -> GraspTarget | None:
        if self._holding is None:
            return None
        if self._holds < self.config.max_arrival_steps and not self.executor.arrived(
                obs, self._holding.palm):
            self._holds += 1
            return self._holding
        self._holding = None
        return None
