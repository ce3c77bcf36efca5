"""One recording as stacked arrays: the common input of every exporter.

An episode is loaded whole (exports are batch jobs; at 30 Hz a five-minute episode with a
512-point cloud is about 60 MB in memory). Missing optional values become NaN so every column
has one dtype and shape; ``has_policy_proposal`` says which proposals are real.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from storage.export.errors import ExportError
from storage.recording.interventions import pre_intervention_mask
from storage.recording.reader import iter_steps, read_events, read_recording_info
from storage.recording.step import EpisodeEvent, EpisodeMeta, is_intervention


@dataclass(frozen=True)
class EpisodeArrays:
    """A recording's steps as arrays of length T (one row per recorded step)."""

    path: Path
    meta: EpisodeMeta
    outcome: str | None
    episode_step: np.ndarray  # (T,) int64; gaps mean steps were dropped
    sim_time: np.ndarray  # (T,) float64 seconds
    wall_time_ns: np.ndarray  # (T,) int64
    control_source: list[str]
    arm_source: list[str]  # who produced the arm's command (older files: control_source)
    hand_source: list[str]  # who produced the hand's command
    trigger: list[str]
    intervention: np.ndarray  # (T,) bool
    qpos: np.ndarray  # (T, dof) float32
    qvel: np.ndarray  # (T, dof) float32
    ee_pose: np.ndarray  # (T, 7) float32, xyz + wxyz
    object_names: list[str]
    object_poses: np.ndarray  # (T, objects, 7) float32
    action: np.ndarray  # (T, A) float32
    policy_proposal: np.ndarray  # (T, A) float32, NaN where none
    has_policy_proposal: np.ndarray  # (T,) bool
    switch_prob: np.ndarray  # (T,) float32, NaN where none
    policy_uncertainty: np.ndarray  # (T,) float32, NaN where none (autonomy records it)
    latency_ms: np.ndarray  # (T,) float32, NaN where none
    points: np.ndarray | None  # (T, N, 3) float32 when every step has N points, else None
    env_states: list[dict[str, np.ndarray] | None]
    final_env_state: dict[str, np.ndarray] | None
    events: list[EpisodeEvent]

    @property
    def length(self) -> int:
        return len(self.episode_step)

    @property
    def pre_intervention(self) -> np.ndarray:
        """(T,) bool: the step lies in a take-over's pre-intervention window, derived from the
        ``takeover`` events (`storage.recording.interventions`)."""
        return pre_intervention_mask(self.episode_step, self.events)


def _optional_float(values: list[float | None]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=np.float32)


def load_episode_arrays(path: str | os.PathLike[str]) -> EpisodeArrays:
    """Read a finished recording into :class:`EpisodeArrays`; refuses an empty one."""
    path = Path(path)
    info = read_recording_info(path)
    steps = list(iter_steps(path))
    if not steps:
        raise ExportError(f"{path} has no steps to export")
    action_dim = len(steps[0].action)
    object_names = list(steps[0].object_poses)
    for step in steps:
        if len(step.action) != action_dim or list(step.object_poses) != object_names:
            raise ExportError(f"{path}: step {step.episode_step} changes the action size or "
                              "the set of objects mid-episode")
    # Points only when every step has a cloud, all of one size.
    clouds = [s.points for s in steps if s.points is not None]
    points = None
    if len(clouds) == len(steps) and len({len(c) for c in clouds}) == 1:
        points = np.stack(clouds).astype(np.float32)
    proposals = np.full((len(steps), action_dim), np.nan, dtype=np.float32)
    for row, step in enumerate(steps):
        if step.policy_proposal is not None:
            proposals[row] = step.policy_proposal
    return EpisodeArrays(
        path=path,
        meta=info.meta,
        outcome=info.outcome,
        episode_step=np.array([s.episode_step for s in steps], dtype=np.int64),
        sim_time=np.array([s.sim_time for s in steps], dtype=np.float64),
        wall_time_ns=np.array([s.wall_time_ns for s in steps], dtype=np.int64),
        control_source=[s.control_source for s in steps],
        arm_source=[s.part_sources[0] for s in steps],
        hand_source=[s.part_sources[1] for s in steps],
        trigger=[s.trigger for s in steps],
        intervention=np.array([is_intervention(s.control_source) for s in steps], dtype=bool),
        qpos=np.stack([s.qpos for s in steps]).astype(np.float32),
        qvel=np.stack([s.qvel for s in steps]).astype(np.float32),
        ee_pose=np.stack([s.ee_pose for s in steps]).astype(np.float32),
        object_names=object_names,
        object_poses=np.array([[s.object_poses[n] for n in object_names] for s in steps],
                              dtype=np.float32).reshape(len(steps), len(object_names), 7),
        action=np.stack([s.action for s in steps]).astype(np.float32),
        policy_proposal=proposals,
        has_policy_proposal=np.array([s.policy_proposal is not None for s in steps], dtype=bool),
        switch_prob=_optional_float([s.switch_prob for s in steps]),
        policy_uncertainty=_optional_float([s.policy_uncertainty for s in steps]),
        latency_ms=_optional_float([s.latency_ms for s in steps]),
        points=points,
        env_states=[s.env_state for s in steps],
        final_env_state=info.final_env_state,
        events=read_events(path),
    )
