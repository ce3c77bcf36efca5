"""Synthetic episodes of a realistic size, for the recorder's benchmark and kill test.

Sizes follow the xArm7 + Ability hand work cell: 13 joints (7 arm + 6 hand), one object, a
512-point object cloud and a ManiSkill-like flattened env state (13 floats per actor, 13 + 2 * dof
per articulation). The values are random: the point is realistic bytes per step, not physics.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from protocol.vocabulary import ControlSource, Trigger, TriggerKind
from storage.recording.step import EpisodeMeta, StepRecord

SYNTHETIC_JOINTS = 13
SYNTHETIC_POINTS = 512


class SyntheticControl(NamedTuple):
    """Who drives a synthetic step: overall source, trigger, and each part's source."""

    source: str
    trigger: str
    arm_source: str
    hand_source: str


_H, _P, _HOLD = ControlSource.HUMAN, ControlSource.POLICY_HAND, ControlSource.HOLD
#: A copilot-like episode as ``(steps, control)`` phases: the hand changes hands while the overall
#: source and trigger stay (a run boundary all the same), and the hand keeps the policy's grip
#: through a hold of the arm.
COPILOT_PHASES: tuple[tuple[int, SyntheticControl], ...] = (
    (5, SyntheticControl(_HOLD, str(Trigger.failure("no_input")), _HOLD, _HOLD)),
    (20, SyntheticControl(_H, TriggerKind.MANUAL, _H, _H)),  # reach: the human drives both
    (30, SyntheticControl(_H, TriggerKind.MANUAL, _H, _P)),  # the hand policy grasps, holds
    (10, SyntheticControl(_HOLD, str(Trigger.failure("stale_input")), _HOLD, _P)),  # arm holds
    (15, SyntheticControl(_H, TriggerKind.MANUAL, _H, _H)),  # released: the human's again
)


def synthetic_controls(phases: Sequence[tuple[int, SyntheticControl]] = COPILOT_PHASES
                       ) -> list[SyntheticControl]:
    """One `SyntheticControl` per step of ``phases``, in order."""
    return [control for steps, control in phases for _ in range(steps)]


def synthetic_meta(episode_id: str = "synthetic-episode", *, control_hz: float = 30.0,
                   joints: int = SYNTHETIC_JOINTS) -> EpisodeMeta:
    """Metadata of a synthetic episode."""
    return EpisodeMeta(
        episode_id=episode_id, session_id="synthetic-session", task="pick_place",
        env_id="Tandem-PickPlace-v1", robot="xarm7_ability", mode="shared",
        control_mode="pd_joint_pos", control_hz=control_hz,
        joint_names=[f"joint_{i}" for i in range(joints)], seed=7,
        reset_options={"object": "cube"}, versions={"tandem": "test"},
    )


def synthetic_step(index: int, rng: np.random.Generator, *, joints: int = SYNTHETIC_JOINTS,
                   points: int | None = SYNTHETIC_POINTS, env_state: bool = True,
                   control: SyntheticControl | None = None) -> StepRecord:
    """Step ``index`` of a synthetic episode: a human drives, the policy proposes; ``control``
    says who drives instead (`synthetic_controls`)."""
    qpos = rng.standard_normal(joints).astype(np.float32)
    quat = rng.standard_normal(4)
    quat /= np.linalg.norm(quat)
    arm: str | None = None  # unsaid: the parts follow the overall source, even if it is changed
    hand: str | None = None
    if control is None:
        human = index % 50 < 40  # four fifths teleoperated, a fifth under the grasp policy
        source: str = ControlSource.HUMAN if human else ControlSource.POLICY_GRASP
        trigger: str = TriggerKind.MANUAL if human else TriggerKind.SWITCHER
    else:
        source, trigger, arm, hand = control
    return StepRecord(
        episode_step=index,
        sim_time=index / 30.0,
        wall_time_ns=time.time_ns(),
        control_source=source,
        arm_source=arm,
        hand_source=hand,
        trigger=trigger,
        operator_seq=index,
        operator_client_time=time.time(),
        operator_input={"type": "hand", "seq": index,
                        "wrist": rng.standard_normal(7).round(5).tolist(),
                        "keypoints": rng.standard_normal((21, 3)).round(5).tolist()},
        action=rng.standard_normal(joints).astype(np.float32),
        policy_proposal=rng.standard_normal(joints).astype(np.float32),
        switch_prob=float(rng.uniform()),
        policy_version="grasp-v3",
        switcher_version="switcher-v2",
        latency_ms=float(rng.uniform(5, 20)),
        qpos=qpos,
        qvel=rng.standard_normal(joints).astype(np.float32),
        ee_pose=np.concatenate([rng.standard_normal(3), quat]).astype(np.float32),
        object_poses={"cube": np.concatenate([rng.standard_normal(3), quat]).astype(np.float32)},
        points=None if points is None else rng.standard_normal((points, 3)).astype(np.float32),
        env_state=None if not env_state else {
            "actors/cube": rng.standard_normal(13).astype(np.float32),
            "articulations/xarm7_ability": rng.standard_normal(13 + 2 * joints).astype(np.float32),
        },
    )
