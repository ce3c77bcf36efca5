"""Human hand keypoints -> Ability-hand joint targets, with dex-retargeting's vector optimizer.

Eq. (3) of Neural Teleop: ``min_q sum_i ||alpha v_i - f_i(q)||^2 + beta ||q - q_prev||^2`` where
`v_i` are the wrist->fingertip vectors of the human hand (in its hand frame, see
`sim.teleop.hand_keypoints`) and `f_i(q)` those of the robot hand (in its `base_link` frame), both
measured by dex-retargeting's robust (Huber) distance. We use dex-retargeting's shipped
`ability_hand_right.yml` teleop config, its `VectorOptimizer` (nlopt SLSQP, joint limits, the
mimic-joint adaptor for the coupled finger joints) and `SeqRetargeting` (each solve starts from the
previous solution: the warm start), pointed at mani-skill's Ability-hand URDF.

One change, for speed: dex-retargeting evaluates the objective with torch autograd, ~0.2 ms per
evaluation and ~10 evaluations per solve, so a solve costs ~2 ms against Neural Teleop's 1.41 ms.
`objective="numpy"` (the default) computes the same Huber loss and its analytic gradient in numpy
(tests check value and gradient against dex-retargeting's own). It also adds the smoothness term
beta||q - q_prev||^2 to the objective *value*; dex-retargeting 0.5 adds it to the gradient only.
`objective="torch"` runs dex-retargeting's optimizer unmodified.

The output goes through a first-order low-pass filter ``y += a (x - y)`` in action order, whose
state `reset` can seed with the hand's current joints so that handing the hand back to the
operator (e.g. after the grasp policy held it) does not jump.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import yaml

from sim.assets import maniskill_robot_asset
from sim.robots.specs import RobotSpec, get_robot_spec
from sim.teleop.errors import InvalidJointsError, TeleopError
from sim.teleop.hand_keypoints import Handedness, to_hand_frame

# dex-retargeting's teleop config for the right Ability hand, and the mani-skill URDF it fits.
_DEX_CONFIG = ("configs", "teleop", "ability_hand_right.yml")
_HAND_URDF = ("ability_hand", "ability_hand_right.urdf")


@dataclass(frozen=True)
class RetargetConfig:
    """Retargeting weights (names follow eq. (3)) and the output filter."""

    scaling: float = 1.0
    """alpha: human -> robot vector scale (the Ability hand is about human-sized)."""
    smoothness: float = 4e-3
    """beta: weight of ||q - q_prev||^2 (dex-retargeting's `normal_delta`)."""
    huber_delta: float = 0.02
    """Metres below which the vector error is penalised quadratically, above linearly."""
    low_pass_alpha: float = 0.4
    """Output filter gain per call in (0, 1]; 1 = no filtering. At the 20 Hz control rate 0.4
    is a ~0.1 s time constant: smooths tracker jitter without making grasps feel late."""
    objective: Literal["numpy", "torch"] = "numpy"

    def __post_init__(self) -> None:
        if not 0.0 < self.low_pass_alpha <= 1.0:
            raise TeleopError(f"low_pass_alpha must be in (0, 1], got {self.low_pass_alpha}")
        if not (self.scaling > 0.0 and self.smoothness >= 0.0 and self.huber_delta > 0.0):
            raise TeleopError("scaling and huber_delta must be > 0, smoothness >= 0")
        if self.objective not in ("numpy", "torch"):
            raise TeleopError(f"objective must be 'numpy' or 'torch', got {self.objective!r}")


class HandRetargeter:
    """Retargets 21 human keypoints to the robot hand's actuated joints (action order)."""

    def __init__(self, config: RetargetConfig | None = None, robot: str = "xarm7_ability") -> None:
        self.config = config or RetargetConfig()
        self.spec: RobotSpec = get_robot_spec(robot)
        if self.spec.gripper_kind != "ability":
            raise TeleopError(
                f"{robot} has a {self.spec.gripper_kind} gripper: retargeting needs the Ability "
                "hand; drive the gripper with sim.teleop.trigger instead"
            )
        self.joint_names: tuple[str, ...] = self.spec.hand_joint_names
        self.lower = np.asarray(self.spec.hand_lower, dtype=np.float64)
        self.upper = np.asarray(self.spec.hand_upper, dtype=np.float64)
        self._retargeting = _build_seq_retargeting(self.config)
        optimizer = self._retargeting.optimizer
        indices = np.asarray(optimizer.target_link_human_indices)
        self._human_origin, self._human_task = indices[0], indices[1]
        dof_names = list(optimizer.robot.dof_joint_names)
        missing = [name for name in self.joint_names if name not in dof_names]
        if missing:
            raise TeleopError(f"hand URDF lacks actuated joints {missing}")
        self._action_from_robot = np.array([dof_names.index(name) for name in self.joint_names])
        target_names = list(optimizer.target_joint_names)
        self._target_from_action = np.array([self.joint_names.index(n) for n in target_names])
        self._filtered: np.ndarray | None = None

    def retarget(self, keypoints: np.ndarray, handedness: Handedness = "right") -> np.ndarray:
        """(n_hand,) joint targets in `joint_names` order for 21 keypoints in any rigid frame.

        A left hand drives the (right) robot hand as its mirror image.
        """
        points = to_hand_frame(keypoints, handedness)
        if handedness == "left":
            points[:, 1] *= -1.0
        vectors = points[self._human_task] - points[self._human_origin]
        robot_q = self._retargeting.retarget(vectors)
        q = np.clip(robot_q[self._action_from_robot], self.lower, self.upper)
        if self._filtered is None:
            self._filtered = q
        else:
            self._filtered = self._filtered + self.config.low_pass_alpha * (q - self._filtered)
        return self._filtered.copy()

    def reset(self, hand_q: np.ndarray | None = None) -> None:
        """Forget the history. With `hand_q` (action order), warm-start the optimizer and seed the
        filter from it, so the next outputs move smoothly away from the hand's current joints."""
        if hand_q is None:
            self._retargeting.reset()
            self._filtered = None
            return
        q = np.asarray(hand_q, dtype=np.float64)
        if q.shape != (len(self.joint_names),) or not np.all(np.isfinite(q)):
            raise InvalidJointsError(
                f"hand_q must be {len(self.joint_names)} finite joints {self.joint_names}, "
                f"got shape {q.shape}"
            )
        q = np.clip(q, self.lower, self.upper)
        self._retargeting.last_qpos = q[self._target_from_action].astype(np.float32)
        self._filtered = q


def _dex_config_dict(config: RetargetConfig) -> dict:
    import dex_retargeting

    path = Path(dex_retargeting.__file__).parent.joinpath(*_DEX_CONFIG)
    with path.open() as handle:
        values = dict(yaml.safe_load(handle)["retargeting"])
    values.update(
        urdf_path=str(maniskill_robot_asset(*_HAND_URDF)),
        scaling_factor=config.scaling,
        normal_delta=config.smoothness,
        huber_delta=config.huber_delta,
        low_pass_alpha=-1.0,  # outside [0, 1]: dex-retargeting's own filter off, we filter
    )
    return values


def _build_seq_retargeting(config: RetargetConfig):  # -> dex_retargeting SeqRetargeting
    from dex_retargeting.retargeting_config import RetargetingConfig

    dex_config = RetargetingConfig.from_dict(_dex_config_dict(config))
    if config.objective == "torch":
        return dex_config.build()
    return _build_numpy(dex_config)


def _build_numpy(dex_config):  # -> SeqRetargeting with a NumpyVectorOptimizer
    from dex_retargeting import yourdfpy
    from dex_retargeting.kinematics_adaptor import MimicJointKinematicAdaptor
    from dex_retargeting.retargeting_config import parse_mimic_joint
    from dex_retargeting.robot_wrapper import RobotWrapper
    from dex_retargeting.seq_retarget import SeqRetargeting

    from sim.teleop._numpy_vector_optimizer import NumpyVectorOptimizer

    robot = RobotWrapper(dex_config.urdf_path)
    optimizer = NumpyVectorOptimizer(
        robot,
        dex_config.target_joint_names,
        target_origin_link_names=dex_config.target_origin_link_names,
        target_task_link_names=dex_config.target_task_link_names,
        target_link_human_indices=dex_config.target_link_human_indices,
        scaling=dex_config.scaling_factor,
        norm_delta=dex_config.normal_delta,
        huber_delta=dex_config.huber_delta,
    )
    urdf = yourdfpy.URDF.load(dex_config.urdf_path, build_scene_graph=False, load_meshes=False)
    has_mimic, sources, mimics, multipliers, offsets = parse_mimic_joint(urdf)
    if has_mimic:
        optimizer.set_kinematic_adaptor(
            MimicJointKinematicAdaptor(
                robot,
                target_joint_names=dex_config.target_joint_names,
                source_joint_names=sources,
                mimic_joint_names=mimics,
                multipliers=multipliers,
                offsets=offsets,
            )
        )
    return SeqRetargeting(optimizer, has_joint_limits=True, lp_filter=None)

