"""Operators' own grasps read back from storage: the operator half of the hybrid dataset.

Episodes are found through the database index (robot, mode: `teleop` by default, where the
operator's retargeted hand drives the fingers) and their recordings fetched from the object
store, as `policies.switcher.recorded` does for the switcher.

A recording does not carry what the learned policy senses: it has the joint positions and the
applied action of every step, but neither joint efforts nor fingertip forces. Both are recomputed
by a one-step replay: the recorded simulation state before step t-1 is set in a workcell of the
same task, robot and object, the recorded action of t-1 is stepped, and the hand is read
(`sim.hand_sensing`): the senses at step t as the simulator gives them from that state (a replay
from a state lacks PhysX's contact caches, so a contact can differ a little from the live one).
A step without a recorded state before it (a recording that stores states sparsely) ends the
sequence there.

Which steps are a grasp: a run of operator-driven steps whose commanded closure (mean of the
closing joints' targets, thumb excluded) is above `GRASP_CLOSURE` rad, extended back over the
steps where the closure was rising into it (the closing itself). Recordings carry no grasp
intent, so this threshold stands in for it.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from policies.errors import DatasetError
from policies.hand.dataset import HandDataset, HandSequence
from policies.hand.features import feature_vector
from sim.hand_sensing import HandSensor
from sim.robots.fingertips import fingertips
from sim.robots.specs import get_robot_spec

if TYPE_CHECKING:
    from sim.workcell import Workcell
    from storage.db import Database
    from storage.objectstore import ObjectStore
    from storage.recording.step import StepRecord

Progress = Callable[[str], None]
GRASP_CLOSURE = 0.6  # rad: fingers this closed hold something (the open preshapes are <= 0.3)
MIN_STEPS = 10  # shorter runs are a twitch, not a grasp


def grasp_segments(closure: np.ndarray, operator: np.ndarray,
                   threshold: float = GRASP_CLOSURE, min_steps: int = MIN_STEPS
                   ) -> list[tuple[int, int]]:
    """[start, end) step ranges of the grasps in an episode: per step, the commanded closure
    and whether the operator drove it."""
    segments: list[tuple[int, int]] = []
    t, n = 0, len(closure)
    while t < n:
        if not (operator[t] and closure[t] > threshold):
            t += 1
            continue
        start = t
        while start > 0 and operator[start - 1] and closure[start - 1] < closure[start]:
            start -= 1
        end = t
        while end < n and operator[end] and closure[end] > threshold:
            end += 1
        if end - start >= min_steps:
            segments.append((start, end))
        t = end
    return segments


def _live_state(recorded: dict[str, np.ndarray], live: Any) -> Any:
    """A recorded (flat, ``"actors/box"``) state shaped like the env's own `live` state dict:
    recordings keep or drop the env batch axis depending on the writer; the env wants it."""
    import torch

    from storage.recording.env_state import unflatten_env_state

    def shaped(node: Any, like: Any, path: str) -> Any:
        if isinstance(like, dict):
            return {k: shaped(node[k], v, f"{path}/{k}") for k, v in like.items()}
        value = np.asarray(node)
        if value.size != like.numel():
            raise DatasetError(f"recorded state {path} has {value.size} values, the scene "
                               f"{like.numel()}")
        return torch.as_tensor(value.reshape(tuple(like.shape)), dtype=like.dtype)

    try:
        return shaped(unflatten_env_state(recorded), live, "")
    except KeyError as exc:
        raise DatasetError(f"recorded state lacks {exc} of this scene") from exc


def operator_sequences(path: str | os.PathLike[str], workcell: Workcell) -> list[HandSequence]:
    """The operator's grasps in one recording (none if it is of another robot or task)."""
    from storage.recording import read_episode
    from storage.recording.step import is_intervention

    meta, step_iter, _ = read_episode(path)
    if meta.robot != workcell.robot or meta.task != workcell.task:
        return []
    spec = get_robot_spec(meta.robot)
    steps: list[StepRecord] = list(step_iter)
    if len(steps) < 2:
        return []
    n_arm = len(spec.arm_joint_names)
    fingers = [i for f, i in zip(fingertips(meta.robot).fingers,
                                 fingertips(meta.robot).closing_indices, strict=True)
               if f != "thumb"]
    hand_actions = np.stack([np.asarray(s.action, dtype=np.float64)[n_arm:] for s in steps])
    closure = hand_actions[:, fingers].mean(axis=1)
    operator = np.array([is_intervention(s.control_source) for s in steps])
    segments = grasp_segments(closure, operator)
    if not segments:
        return []
    workcell.reset(int(meta.seed or 0), dict(meta.reset_options))
    sensor = HandSensor(workcell.env, workcell.robot)
    live = workcell.env.get_state_dict()
    sequences = []
    for start, end in segments:
        features, deltas = [], []
        for t in range(max(start, 1), end):
            before = steps[t - 1]
            if before.env_state is None:
                break
            workcell.env.set_state_dict(_live_state(before.env_state, live))
            workcell.step(np.asarray(before.action, dtype=np.float64))
            sensing = sensor.read()
            if not sensing.valid:
                break
            features.append(feature_vector(sensing.q, sensing.effort, sensing.tip_forces))
            deltas.append(hand_actions[t] - sensing.q)
        if len(features) >= MIN_STEPS:
            sequences.append(HandSequence(
                f"{meta.episode_id}@{start}", "operator",
                str(meta.reset_options.get("object_id", "")), np.stack(features),
                np.stack(deltas)))
    return sequences


def recorded_hand_dataset(database: Database, object_store: ObjectStore,
                          robot: str = "xarm7_ability", task: str = "pick_place",
                          modes: Sequence[str] = ("teleop",), limit: int | None = None,
                          progress: Progress | None = None) -> HandDataset:
    """Every operator grasp in the ended episodes of `modes` (robot, task) in storage."""
    from sim.workcell import Workcell
    from storage.db import EpisodeFilter, EpisodeStatus, list_episodes

    rows: list[tuple[str, str]] = []
    with database.read() as tx:
        for mode in modes:
            criteria = EpisodeFilter(
                task=task, robot=robot, mode=mode,
                status=(EpisodeStatus.SUCCEEDED, EpisodeStatus.FAILED, EpisodeStatus.ABORTED,
                        EpisodeStatus.INTERRUPTED),
                sort="started_at", limit=limit)
            rows += [(str(e.id), e.recording_key) for e in list_episodes(tx, criteria)
                     if e.recording_key]
    sequences: list[HandSequence] = []
    with tempfile.TemporaryDirectory(prefix="tandem-hand-") as tmp, \
            Workcell(task, robot) as workcell:
        for n, (episode_id, key) in enumerate(rows, start=1):
            local = object_store.get_file(key, Path(tmp) / f"{episode_id}.mcap")
            sequences += operator_sequences(local, workcell)
            os.unlink(local)
            if progress is not None and (n % 10 == 0 or n == len(rows)):
                progress(f"[hand] recordings read {n}/{len(rows)}: {len(sequences)} operator "
                         f"grasps")
    if not sequences and rows:
        raise DatasetError(f"none of the {len(rows)} {'/'.join(modes)} recordings of {robot} "
                           f"in {database.url} has an operator grasp")
    return HandDataset(sequences, {
        "source": "storage", "database": database.url, "robot": robot, "task": task,
        "modes": list(modes), "recordings": len(rows), "grasps": len(sequences),
        "senses": "efforts and fingertip forces recomputed by a one-step replay of the "
                  "recorded states (recordings carry neither)"})
