"""What a task policy sees at a step, as numbers: robot state plus the objects.

A `TaskFrame` is one step in a neutral form, whether it came from a recording
(`policies.task.recorded`) or from the live simulator (`policies.task.policy`): joints in action
order, the end-effector pose, every task object's pose and the target's cloud, all in the robot
base frame. `InputSpec` says how frames become network inputs, and is stored in the checkpoint so
that training and inference build the same vector:

- **robot**: arm joints, hand joints, the end-effector position and rotation (6D: the first two
  columns of its matrix, continuous where quaternions are not), and the joint targets in force
  (the last command: the arm's as its offset from the measured joints, the hand's as they are).
  A position-controlled arm lags its targets, and teleoperation streams each target from the
  previous one, not from the measured joints (`sim.teleop.ik.ArmIK.step`); the lag (about three
  times a step's motion while the arm moves) is state the joints alone do not show;
- **target object**, one of two ways (`ObjectInput`):
  - ``points``: the object's point cloud (what the depth camera sees): its centroid in the vector,
    the centred cloud through the PointNet (shape and extent; the centroid carries where it is);
  - ``pose``: its pose (position + 6D rotation), for recordings without clouds;
- **fixtures** (the box of pick_place, the base block of stack): position + 6D rotation each, by
  name in sorted order. No recording holds a fixture's cloud, and a fixture is where the goal is,
  so its pose is the input either way (in a lab: a calibrated or tagged fixture);
- **relative positions**: the target in the end-effector frame, each fixture minus the target
  and each fixture in the end-effector frame. An MLP could compute these itself, but with a few
  dozen demonstrations it learns them badly; given, they are what the reach, the grasp and the
  carry are about.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from policies.clouds import fixed_size_cloud
from policies.errors import PolicyInputError
from policies.geometry import quat_wxyz_to_matrix, rotation_to_6d

ObjectInput = Literal["points", "pose"]
OBJECT_INPUTS: tuple[ObjectInput, ...] = ("points", "pose")
POSE_DIM = 9  # position + 6D rotation


@dataclass(frozen=True)
class TaskFrame:
    """One step in the robot base frame: the observation a policy acts on."""

    arm_q: np.ndarray  # (n_arm,) action order
    hand_q: np.ndarray  # (n_hand,) action order
    ee_pose: np.ndarray  # (7,) xyz + wxyz
    objects: Mapping[str, np.ndarray]  # name -> (7,) pose: the target and the fixtures
    target: str  # key of the target in `objects`
    points: np.ndarray | None = None  # (M, 3) target cloud; None while the camera cannot see it
    command: np.ndarray | None = None  # (action_dim,) targets in force; None: the measured joints

    def command_or_measured(self) -> np.ndarray:
        """The joint targets in force, action order (the measured joints before any command)."""
        if self.command is not None:
            return np.asarray(self.command, dtype=np.float64)
        return np.concatenate([np.asarray(self.arm_q, np.float64),
                               np.asarray(self.hand_q, np.float64)])


@dataclass(frozen=True)
class InputSpec:
    """How frames become inputs; saved in the checkpoint (`as_dict`), checked on load."""

    n_arm: int
    n_hand: int
    object_input: ObjectInput
    fixtures: tuple[str, ...]  # fixture names, sorted
    n_points: int = 32  # cloud size the PointNet sees (points input only)

    def __post_init__(self) -> None:
        if self.object_input not in OBJECT_INPUTS:
            raise PolicyInputError(f"object input must be one of {OBJECT_INPUTS}, got "
                                   f"{self.object_input!r}")
        if min(self.n_arm, self.n_hand, self.n_points) < 1:
            raise PolicyInputError(f"input sizes must be positive: {self}")

    @property
    def uses_points(self) -> bool:
        """Whether the network takes the target's cloud."""
        return self.object_input == "points"

    @property
    def vector_dim(self) -> int:
        """Length of the flat input vector."""
        target = 3 if self.uses_points else POSE_DIM
        n_fix = len(self.fixtures)
        robot = 2 * (self.n_arm + self.n_hand) + POSE_DIM
        return robot + target + 3 + n_fix * (POSE_DIM + 6)

    def as_dict(self) -> dict[str, Any]:
        """Plain data for the checkpoint."""
        return {"n_arm": self.n_arm, "n_hand": self.n_hand, "object_input": self.object_input,
                "fixtures": list(self.fixtures), "n_points": self.n_points}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> InputSpec:
        """Inverse of `as_dict`."""
        return cls(int(data["n_arm"]), int(data["n_hand"]), data["object_input"],
                   tuple(str(f) for f in data["fixtures"]), int(data["n_points"]))


def fixtures_of(frame: TaskFrame) -> tuple[str, ...]:
    """The frame's fixture names (every object but the target), sorted."""
    return tuple(sorted(name for name in frame.objects if name != frame.target))


def pose_features(pose: np.ndarray) -> np.ndarray:
    """(9,) position + 6D rotation of a (7,) xyz + wxyz pose."""
    pose = np.asarray(pose, dtype=np.float64)
    return np.concatenate([pose[:3], rotation_to_6d(quat_wxyz_to_matrix(pose[3:]))])


def cloud_of(frame: TaskFrame, spec: InputSpec, rng: np.random.Generator) -> np.ndarray:
    """(n_points, 3) float32 resample of the frame's cloud; `PolicyInputError` if it has none."""
    if frame.points is None:
        raise PolicyInputError("this step has no object cloud")
    return fixed_size_cloud(frame.points, spec.n_points, rng=rng)


def frame_vector(frame: TaskFrame, spec: InputSpec, cloud: np.ndarray | None = None
                 ) -> np.ndarray:
    """(spec.vector_dim,) float32 input vector; `cloud` (the resampled one) for points input."""
    arm = np.asarray(frame.arm_q, dtype=np.float64)
    hand = np.asarray(frame.hand_q, dtype=np.float64)
    if arm.shape != (spec.n_arm,) or hand.shape != (spec.n_hand,):
        raise PolicyInputError(f"expected {spec.n_arm} arm and {spec.n_hand} hand joints, got "
                               f"{arm.shape} and {hand.shape}")
    if fixtures_of(frame) != spec.fixtures:
        raise PolicyInputError(f"the scene's fixtures {list(fixtures_of(frame))} are not the "
                               f"policy's {list(spec.fixtures)}")
    ee = np.asarray(frame.ee_pose, dtype=np.float64)
    if spec.uses_points:
        if cloud is None:
            raise PolicyInputError("a points policy needs the object's cloud")
        target_position = np.asarray(cloud, dtype=np.float64).mean(axis=0)
        target = target_position
    else:
        pose = np.asarray(frame.objects[frame.target], dtype=np.float64)
        target_position, target = pose[:3], pose_features(pose)
    command = frame.command_or_measured()
    if command.shape != (spec.n_arm + spec.n_hand,):
        raise PolicyInputError(f"the command has shape {command.shape}, expected "
                               f"({spec.n_arm + spec.n_hand},)")
    ee_rotation = quat_wxyz_to_matrix(ee[3:])
    parts: list[np.ndarray] = [arm, hand, pose_features(ee), command[:spec.n_arm] - arm,
                               command[spec.n_arm:], target,
                               ee_rotation.T @ (target_position - ee[:3])]
    for name in spec.fixtures:
        fixture = np.asarray(frame.objects[name], dtype=np.float64)
        parts += [pose_features(fixture), fixture[:3] - target_position,
                  ee_rotation.T @ (fixture[:3] - ee[:3])]
    vector = np.concatenate(parts)
    if not np.all(np.isfinite(vector)):
        raise PolicyInputError("the observation has non-finite values")
    return vector.astype(np.float32)


def centred(cloud: np.ndarray) -> np.ndarray:
    """(..., N, 3) clouds minus their own centroids: what the PointNet sees (the centroid is in
    the vector), so it learns shape and extent rather than re-learning position."""
    cloud = np.asarray(cloud, dtype=np.float32)
    return cloud - cloud.mean(axis=-2, keepdims=True)


POINTS_COVERAGE = 0.95
"""``auto`` takes points when at least this share of the training steps hold a cloud."""


def input_spec_for(frames: Sequence[TaskFrame], n_arm: int, n_hand: int,
                   object_input: ObjectInput | Literal["auto"], n_points: int) -> InputSpec:
    """The spec for training frames. ``auto`` chooses by what the data holds: points when at
    least `POINTS_COVERAGE` of the steps have a cloud (the others carry the last cloud forward or,
    before the first one, are left out: `policies.task.dataset`), else the pose."""
    if not frames:
        raise PolicyInputError("no frames to choose inputs from")
    if object_input == "auto":
        seen = sum(f.points is not None for f in frames) / len(frames)
        object_input = "points" if seen >= POINTS_COVERAGE else "pose"
    return InputSpec(n_arm, n_hand, object_input, fixtures_of(frames[0]), n_points)
