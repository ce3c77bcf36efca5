"""The worker's episode recordings: `storage.recording.EpisodeRecorder`, kept off the loop.

`EpisodeRecorder.write` is already non-blocking and bounded; its `close` drains and fsyncs, which
can take a while, so recordings are closed on a thread of their own and the loop goes on.
`episode_meta` and `step_record` say what a recording holds of an episode and of each step.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from protocol import ControlSource
from server.worker.episode import Episode
from server.worker.events import Outcome, PartSources, ResetOptions
from server.worker.messages import OperatorSample, WorkerConfig
from server.worker.scene import Capture
from sim.registry import env_id
from sim.workcell import Observation
from storage.recording import EpisodeMeta, EpisodeRecorder, RecordingSummary, StepRecord
from storage.recording.ids import episode_recording_id

log = logging.getLogger(__name__)


def flatten_env_state(state: Mapping[str, object], prefix: str = ""
                      ) -> dict[str, np.ndarray]:
    """`Workcell.save_state()["sim"]` (nested dicts of arrays) as ``{"actors/box": array}``."""
    flat: dict[str, np.ndarray] = {}
    for key, value in state.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten_env_state(value, f"{name}/"))
        else:
            flat[name] = np.asarray(value)
    return flat


class EpisodeRecording:
    def __init__(self, directory: Path, meta: EpisodeMeta) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        self.path = directory / f"{meta.episode_id}.mcap"
        self._recorder = EpisodeRecorder(self.path, meta)
        self.episode_id = meta.episode_id

    def write(self, step: StepRecord) -> bool:
        return self._recorder.write(step)

    def event(self, kind: str, step: int, payload: dict[str, object] | None = None) -> None:
        self._recorder.event(kind, step, payload)

    @property
    def steps_dropped(self) -> int:
        return self._recorder.steps_dropped

    def close_in_background(
        self,
        outcome: Outcome,
        reason: str | None,
        final_env_state: dict[str, np.ndarray] | None,
        on_done: Callable[[RecordingSummary | None, str | None], None],
    ) -> threading.Thread:
        def close() -> None:
            try:
                summary = self._recorder.close(outcome, final_env_state=final_env_state,
                                               failure_reason=reason)
            except Exception as exc:  # the partial file stays for recover_interrupted
                log.exception("closing recording %s failed", self.path)
                on_done(None, f"{type(exc).__name__}: {exc}")
                return
            on_done(summary, None)

        thread = threading.Thread(target=close, name=f"close-{self.episode_id}", daemon=True)
        thread.start()
        return thread


@dataclass(frozen=True)
class StepAnnotation:
    """What the control mode adds to a step's record (nothing, in teleop)."""

    policy_proposal: np.ndarray | None = None
    """The policy's proposal: in `autonomy` on every step, the human's included (the DAgger
    label); in the assisted modes only while the grasp policy drives."""
    switch_prob: float | None = None
    policy_version: str | None = None
    switcher_version: str | None = None
    hand_reason: str | None = None
    """Copilot: why the hand policy held its last command this step (unusable sensing)."""
    policy_uncertainty: float | None = None
    """Autonomy: the task policy's uncertainty this step (finite, else None)."""


def episode_meta(config: WorkerConfig, episode: Episode, obs: Observation, *,
                 reset_options: ResetOptions, device: str | None, action_joint_names: list[str],
                 agent_uid: str, control_hz: float, camera: dict[str, list[float]]
                 ) -> EpisodeMeta:
    """The recording's header: seed and reset options with the env id reproduce the scene."""
    return EpisodeMeta(
        episode_id=episode_recording_id(config.session_id, episode.index),
        session_id=config.session_id, task=config.task, env_id=env_id(config.task),
        robot=config.robot, mode=config.mode, control_mode="pd_joint_pos", control_hz=control_hz,
        joint_names=list(obs.joint_names), seed=episode.seed, reset_options=dict(reset_options),
        env_kwargs={"robot_uids": agent_uid, "object_split": "train"},
        operator_id=config.operator, device=device,
        max_episode_steps=int(config.episode_time_limit_s * control_hz),
        extra={"action_joint_names": list(action_joint_names), "episode_index": episode.index,
               "target_object": obs.target_object, "camera": camera,
               **({"rewound_from": episode.rewound_from.payload()}
                  if episode.rewound_from is not None else {})},
    )


def step_record(*, episode_step: int, before: Observation, action: np.ndarray,
                source: ControlSource, trigger: str, applied: OperatorSample | None,
                annotation: StepAnnotation, latency_ms: float | None, captured: Capture,
                parts: PartSources | None = None) -> StepRecord:
    """One step as recorded: the observation it acted on (`before`), with what it captured of
    it, who drove and why (`source`: who held the robot's authority; `parts`: who produced the
    arm's and the hand's commands, None: `source` for both), the operator input it applied and
    the action."""
    message = applied.message if applied is not None else None
    parts = parts if parts is not None else PartSources.whole(source)
    return StepRecord(
        episode_step=episode_step, sim_time=before.sim_time, wall_time_ns=time.time_ns(),
        control_source=source.value, trigger=trigger,
        arm_source=parts.arm.value, hand_source=parts.hand.value,
        operator_seq=message.seq if message is not None else None,
        operator_client_time=message.t if message is not None else None,
        operator_input=message.model_dump(mode="json") if message is not None else None,
        action=np.asarray(action, dtype=np.float64).copy(),
        policy_proposal=annotation.policy_proposal, switch_prob=annotation.switch_prob,
        policy_version=annotation.policy_version, switcher_version=annotation.switcher_version,
        hand_reason=annotation.hand_reason, policy_uncertainty=annotation.policy_uncertainty,
        latency_ms=latency_ms, qpos=before.qpos, qvel=before.qvel, ee_pose=before.ee_pose,
        object_poses=before.objects, points=captured.points, env_state=captured.env_state,
    )
