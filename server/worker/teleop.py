"""Operator samples -> absolute joint targets: clutch mapping + differential IK + hand mapping.

Arm: `sim.teleop.clutch.ClutchMapping` turns the device pose (controller, or the tracked wrist)
into an EE target while the clutch is engaged; `sim.teleop.ik.ArmIK` moves the arm one control
step towards it. The IK integrates from the *commanded* joints (not the measured ones) so that
the joint-position controller's tracking lag does not drag the target back each step; at every
engage the command re-syncs to the measured joints, so an arm stopped by contact does not carry
a stale offset into the next stroke.

Clutch. Controller: engaged while ``grip > 0.5`` OR latched by a ``clutch_engage`` intent (until
``clutch_release``). Tracked hand: intents only. Pinch is deliberately NOT a clutch: closing the
hand to grasp would then also freeze or drag the arm; a bridge without a button may turn a
gesture of its own into clutch intents. A hold (stale input, disconnect, pause) opens the clutch;
when input returns and the clutch is still wanted it engages anew at the device's pose then, so
the robot never jumps.

Hand: controller trigger -> `sim.teleop.trigger.TriggerMapping` (Ability power grasp / panda
gripper). Tracked hand on the Ability hand -> `sim.teleop.retarget.HandRetargeter`; on panda the
thumb-index pinch (device ``pinch`` if sent, else fingertip distance) closes the gripper.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from protocol import Alignment, ControllerInput, HandInput
from protocol.hand import FINGERTIP_INDICES
from server.worker.alignment import FRAME_ALIGNMENTS, alignment_message
from server.worker.messages import OperatorSample
from sim.robots.specs import RobotSpec
from sim.teleop.clutch import ClutchConfig, ClutchMapping, WorkspaceBox
from sim.teleop.ik import ArmIK
from sim.teleop.transforms import pose_from_position_quaternion
from sim.teleop.trigger import TriggerMapping

if TYPE_CHECKING:
    from sim.teleop.retarget import HandRetargeter

GRIP_ENGAGE_THRESHOLD = 0.5
# Robot base frame box the EE target is clamped into: covers every task's objects and goals
# (x 0.4-0.55 m, |y| < 0.2 m) with margin, and keeps targets above the table top (z = 0).
DEFAULT_WORKSPACE = WorkspaceBox(lower=(0.15, -0.45, 0.005), upper=(0.80, 0.45, 0.65))
# Thumb-index fingertip distance (m) of an open and of a pinched hand, for the panda gripper.
_PINCH_OPEN_M, _PINCH_CLOSED_M = 0.09, 0.02


def _device_pose(sample: ControllerInput | HandInput) -> np.ndarray:
    pose = sample.pose if isinstance(sample, ControllerInput) else sample.wrist
    return pose_from_position_quaternion(np.asarray(pose.p), np.asarray(pose.q))


class TeleopMapper:
    def __init__(self, spec: RobotSpec, control_dt: float, *, translation_scale: float = 1.0,
                 workspace: WorkspaceBox | None = DEFAULT_WORKSPACE) -> None:
        self.spec = spec
        self.dt = control_dt
        self.translation_scale = translation_scale
        self.workspace = workspace
        self.ik = ArmIK.for_robot(spec.name)
        self.trigger = TriggerMapping.for_robot(spec.name)
        # Built on the first tracked-hand sample (~1 s of set-up), or by `warm_up`.
        self._retargeter: HandRetargeter | None = None
        self.frame = "y_up"
        self.clutch = self._new_clutch()
        self._latched = False
        self._n_arm = len(spec.arm_joint_names)
        self._command = spec.rest_action.copy()
        self._measured_arm = self._command[:self._n_arm].copy()
        self._held_hand: np.ndarray | None = None

    def _new_clutch(self) -> ClutchMapping:
        return ClutchMapping(ClutchConfig(alignment=FRAME_ALIGNMENTS[self.frame],
                                          translation_scale=self.translation_scale,
                                          workspace=self.workspace))

    # ------------------------------------------------------------------ state changes

    def alignments(self) -> dict[str, Alignment]:
        return {frame: alignment_message(frame, self.translation_scale)
                for frame in FRAME_ALIGNMENTS}

    def reset(self, arm_q: np.ndarray, hand_q: np.ndarray) -> None:
        """A new episode: command the measured joints, open the clutch."""
        self._command = np.concatenate([arm_q, hand_q]).astype(np.float64)
        self._measured_arm = np.asarray(arm_q, dtype=np.float64).copy()
        self.clutch = self._new_clutch()
        self._latched = False
        self._held_hand = None
        if self._retargeter is not None:
            self._retargeter.reset(np.asarray(hand_q, dtype=np.float64))

    def observe(self, arm_q: np.ndarray) -> None:
        """The measured arm joints after a step (used to re-sync the command at engage)."""
        self._measured_arm = np.asarray(arm_q, dtype=np.float64)

    def set_device_frame(self, frame: str) -> None:
        if frame not in FRAME_ALIGNMENTS:
            raise ValueError(f"unknown device frame {frame!r}")
        if frame != self.frame:
            self.frame = frame
            self.clutch = self._new_clutch()

    def set_clutch_latch(self, engaged: bool) -> None:
        self._latched = engaged

    def open_clutch(self) -> None:
        """Open the clutch (a hold); the latch stays, so it re-engages when input returns."""
        self.clutch.release()

    def forget_operator(self) -> None:
        """A connection came or went: nothing of the previous one's clutch state carries over."""
        self._latched = False
        self.clutch.release()

    def adopt(self, command: np.ndarray) -> None:
        """Another controller (the grasp policy) drove the robot: continue from its last
        command with the clutch open, so the next engage re-anchors where the robot is and a
        hold holds where it is, not where the operator last left it."""
        self._command = np.asarray(command, dtype=np.float64).copy()
        self.clutch.release()

    def hold_hand(self) -> None:
        """Keep the hand at its commanded posture whatever the operator does (a held grasp,
        after `adopt` took the policy's hand)."""
        self._held_hand = self._command[self._n_arm:].copy()

    @property
    def held_hand(self) -> np.ndarray | None:
        """The hand posture `hold_hand` keeps (None: the operator's hand drives it)."""
        return None if self._held_hand is None else self._held_hand.copy()

    def free_hand(self) -> None:
        """The operator's hand drives the hand again."""
        self._held_hand = None

    def clutch_wanted(self, sample: OperatorSample) -> bool:
        """Whether the operator holds the clutch with this sample (grip or latch)."""
        message = sample.message
        return self._latched or (
            isinstance(message, ControllerInput) and message.grip > GRIP_ENGAGE_THRESHOLD)

    def operator_closure(self, sample: OperatorSample) -> float:
        """How closed the operator's hand is, 0 open .. 1 closed (trigger, or pinch)."""
        message = sample.message
        if isinstance(message, ControllerInput):
            return float(message.trigger)
        return _pinch_closure(message)

    @staticmethod
    def device_position(sample: OperatorSample) -> np.ndarray:
        """The device's (controller or wrist) position, in its own tracking frame."""
        return _device_pose(sample.message)[:3, 3].copy()

    @property
    def clutch_engaged(self) -> bool:
        return self.clutch.engaged

    # ------------------------------------------------------------------ mapping

    def hold(self) -> np.ndarray:
        """The last command: the robot holds still."""
        return self._command.copy()

    def apply(self, sample: OperatorSample) -> np.ndarray:
        message = sample.message
        device = _device_pose(message)
        wanted = self.clutch_wanted(sample)
        if wanted and not self.clutch.engaged:
            self._command[:self._n_arm] = self._measured_arm
            self.clutch.engage(device, self.ik.forward(self._measured_arm))
        elif not wanted and self.clutch.engaged:
            self.clutch.release()
        if self.clutch.engaged:
            target = self.clutch.target(device)
            self._command[:self._n_arm] = self.ik.step(self._command[:self._n_arm], target,
                                                       self.dt)
        if self._held_hand is not None:
            self._command[self._n_arm:] = self._held_hand
        else:
            self._command[self._n_arm:] = self._hand(message)
        return self._command.copy()

    def _hand(self, message: ControllerInput | HandInput) -> np.ndarray:
        if isinstance(message, ControllerInput):
            return self.trigger.hand_q(message.trigger)
        if self.spec.gripper_kind == "ability":
            return self._retarget(message)
        return self.trigger.hand_q(_pinch_closure(message))

    def _retarget(self, message: HandInput) -> np.ndarray:
        if self._retargeter is None:
            from sim.teleop.retarget import HandRetargeter

            self._retargeter = HandRetargeter(robot=self.spec.name)
            self._retargeter.reset(self._command[self._n_arm:].copy())
        return self._retargeter.retarget(np.asarray(message.keypoints), message.handedness)

    def warm_up(self) -> None:
        """Build the lazily built parts now (the worker calls this before reporting ready)."""
        if self.spec.gripper_kind == "ability" and self._retargeter is None:
            from sim.teleop.retarget import HandRetargeter

            self._retargeter = HandRetargeter(robot=self.spec.name)


def _pinch_closure(message: HandInput) -> float:
    if message.pinch is not None:
        return float(message.pinch)
    thumb, index = (np.asarray(message.keypoints[i]) for i in FINGERTIP_INDICES[:2])
    distance = float(np.linalg.norm(thumb - index))
    closure = (_PINCH_OPEN_M - distance) / (_PINCH_OPEN_M - _PINCH_CLOSED_M)
    return float(np.clip(closure, 0.0, 1.0))
