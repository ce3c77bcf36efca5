"""`TaskPolicy`: a trained task-policy ensemble as the autonomy mode runs it.

The API a mode calls:

- ``TaskPolicy.load(path, task, robot)``: the checkpoint (default: the shipped one), or a
  `CheckpointError` that names the file and how to train one;
- ``check_observation(obs)``: after the first reset, a `CheckpointError` if the scene's objects are
  not the ones the policy was trained on (another task's fixtures);
- ``reset()`` at each episode's start (it forgets the last cloud it saw);
- ``act(obs, points, command)`` once per control step: a `TaskAction` (``action,
  uncertainty``), the next absolute joint targets (arm then hand, clipped to the robot's limits;
  the network's end-effector motion through one IK step, `policies.task.arm_space`)
  and the members' disagreement (`policies.task.uncertainty`); `points` is the target's cloud
  this step (the session scene's `policy_points()`), or None while it is hidden: the policy then
  uses the last cloud it saw; `command` is the action applied at the previous step (the joint
  targets in force), which the policy's own motion is an increment on. Left out, it is the
  policy's own previous proposal (the measured joints after `reset`): right while the policy
  drives; after a hand-back from the human, pass what the human's last step applied;
- ``validate(action)``: why an action must not be executed, or None (`policies.task.validation`).

With an action chunk (``chunk`` > 1) the policy predicts that many steps ahead every step and
executes the temporal ensemble of its recent plans for this step (`policies.task.chunking`); a
`command` that is not its own previous proposal (someone else drove in between) drops the old
plans.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from policies.errors import CheckpointError, PolicyInputError
from policies.task.arm_space import MOTION_DIM, ArmSpace, mean_pose
from policies.task.checkpoint import load_task_policy, train_command
from policies.task.chunking import TemporalEnsemble
from policies.task.features import TaskFrame, cloud_of, fixtures_of, frame_vector
from policies.task.model import TaskEnsemble
from policies.task.uncertainty import disagreement
from policies.task.validation import invalid_reason
from sim.robots.specs import RobotSpec, get_robot_spec
from sim.workcell import Observation


class TaskAction(NamedTuple):
    """One step's proposal: absolute joint targets and the ensemble's disagreement on them."""

    action: np.ndarray  # (action_dim,) arm then hand, clipped to the joint limits
    uncertainty: float  # members' std per joint in standard units, averaged over the joints


class TaskPolicy:
    """A `TaskEnsemble` that acts on workcell observations."""

    def __init__(self, ensemble: TaskEnsemble, version: str, path: str = "",
                 cloud_seed: int = 0) -> None:
        self.ensemble = ensemble.eval()
        self.version = version
        self.path = path
        self.robot_spec: RobotSpec = get_robot_spec(ensemble.robot)
        self.arm = ArmSpace(ensemble.robot)
        self._cloud_seed = cloud_seed
        self._rng = np.random.default_rng(cloud_seed)
        self._last_cloud: np.ndarray | None = None
        self._command: np.ndarray | None = None  # the policy's previous proposal
        self._plans = TemporalEnsemble(ensemble.net.chunk)
        self.last_closure: float | None = None  # the members' mean closure probability

    @classmethod
    def load(cls, path: str | os.PathLike[str] | None = None, task: str = "pick_place",
             robot: str = "xarm7_ability") -> TaskPolicy:
        """The `task` policy for `robot` at `path` (default: the shipped one)."""
        ensemble, checkpoint = load_task_policy(path, task, robot)
        from policies.task.checkpoint import default_task_path

        return cls(ensemble, checkpoint.version, str(path or default_task_path(task)))

    @property
    def task(self) -> str:
        """The task it was trained for."""
        return self.ensemble.task

    @property
    def robot(self) -> str:
        """The robot it was trained for."""
        return self.ensemble.robot

    def check_observation(self, obs: Observation) -> None:
        """Refuse a scene whose objects are not the ones the policy was trained on."""
        frame = self.frame_of(obs, None)
        if fixtures_of(frame) != self.ensemble.spec.fixtures:
            raise CheckpointError(
                f"{self.path or self.version} was trained on a scene with "
                f"{list(self.ensemble.spec.fixtures)} beside the target; this one has "
                f"{list(fixtures_of(frame))}; train one with "
                f"{train_command(self.task, self.robot, Path(self.path or 'policy.pt'))}")

    def reset(self) -> None:
        """Start an episode: forget the last cloud and command, reseed the cloud resampling."""
        self._rng = np.random.default_rng(self._cloud_seed)
        self._last_cloud = None
        self._command = None
        self._plans.reset()
        self.last_closure = None

    def frame_of(self, obs: Observation, points: np.ndarray | None,
                 command: np.ndarray | None = None) -> TaskFrame:
        """The observation as a `TaskFrame`."""
        return TaskFrame(obs.arm_q, obs.hand_q, obs.ee_pose, obs.objects, obs.target_object,
                         points, command)

    def act(self, obs: Observation, points: np.ndarray | None = None,
            command: np.ndarray | None = None) -> TaskAction:
        """The next action and its uncertainty (see the module's docstring)."""
        if command is None:
            command = self._command
        elif self._command is None or not np.allclose(command[:self.ensemble.spec.n_arm],
                                                      self._command[:self.ensemble.spec.n_arm],
                                                      atol=1e-9):
            # Someone else drove the arm: the old plans start from elsewhere. (A hand someone
            # else holds, `policies.task.grasp_handoff`, leaves the arm's plans valid.)
            self._plans.reset()
        frame = self.frame_of(obs, points, command)
        spec = self.ensemble.spec
        cloud = None
        if spec.uses_points:
            if points is not None:
                self._last_cloud = cloud_of(frame, spec, self._rng)
            if self._last_cloud is None:
                raise PolicyInputError("the task policy has not seen the object's cloud yet")
            cloud = self._last_cloud
        vector = frame_vector(frame, spec, cloud)
        raw, closure, standard = self.ensemble.predict(
            vector[None], None if cloud is None else cloud[None])
        motions = raw[:, 0].mean(axis=0).astype(np.float64)  # (H, 6 + n_hand) members' mean
        if not np.all(np.isfinite(motions)):
            # A broken network (NaN weights, an overflow) proposes no pose to go to: propose
            # nothing finite, which `validate` refuses (the step holds, the mode hands over as
            # policy_invalid), rather than let the geometry below fail on it.
            self._command = None
            return TaskAction(np.full(len(self.robot_spec.action_lower), np.nan), float("nan"))
        command = frame.command_or_measured()
        poses = np.stack([self.arm.target_pose(command[:spec.n_arm], m[:MOTION_DIM])
                          for m in motions])
        plan = np.concatenate([poses.reshape(len(poses), 16), motions[:, MOTION_DIM:]], axis=1)
        rows, weights = self._plans.step(plan)
        pose = mean_pose(rows[:, :16].reshape(-1, 4, 4), weights)
        hand = (weights[:, None] * rows[:, 16:]).sum(axis=0) / weights.sum()
        arm = self.arm.joints_towards(command[:spec.n_arm], pose)
        action = np.clip(np.concatenate([arm, hand]), self.robot_spec.action_lower,
                         self.robot_spec.action_upper)
        self._command = action if np.all(np.isfinite(action)) else None
        self.last_closure = float(closure[:, 0].mean())
        return TaskAction(action, float(disagreement(standard[:, :, 0])[0]))

    def validate(self, action: np.ndarray, current_arm_q: np.ndarray | None = None
                 ) -> str | None:
        """Why `action` must not be executed on this robot, or None (NaN is invalid; actions
        clipped to the limits are fine)."""
        return invalid_reason(action, self.robot_spec, current_arm_q)
