"""Task-policy training data from a dataset version (`storage.dataset_versions`).

A version's manifest names, per episode, its recording (key and SHA-256) and the step ranges
that count: a whole successful episode, or a failed one's corrective segments with their
pre-intervention windows. Each recording is fetched from the object store, checked against its
digest (a recording changed since the freeze is refused: the version would no longer be what
its hash says) and read as `policies.task.recorded` reads one, joints by name and the targets
in force from the previous step's action, whoever chose it. Every contiguous run of included
steps becomes one `Demonstration` (its action chunks end with it: a correction's last steps do
not reach into what the policy did after the hand-back), all of one episode in one split group.

Per step the demonstration carries its `policies.task.weighting.StepClass` (from the recorded
control source and the recording's take-over windows) and, on the human's steps, the policy's
recorded proposal (the DAgger label; NaN where none).

The steps of the task policy's own grasp hand-overs (`protocol.vocabulary.is_handed_over_step`:
the grasp policy grasping for it, then holding its grip while it carries) are left out, as holds
are, and cut the runs around them. Their actions are the grasp policy's, which backs off to its
pre-grasp before it closes: an approach's action chunks that reached into them, and their
closure labels (open, while the grasp policy approaches), taught the task policy to back away
where it had asked to close, and a version retrained on its own hand-over episodes handed over
later or never (26 of 50 gate seeds against the incumbent's 42; without them, 36:
docs/benchmarks.md, "DAgger: what trains the task policy"). What the task policy does there is
the grasp policy's job whenever a session hands over.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from policies.errors import DatasetError
from policies.task.dataset import Demonstration
from policies.task.features import TaskFrame
from policies.task.recorded import _target_of
from policies.task.weighting import step_class, steps_by_class
from protocol.vocabulary import HUMAN_SOURCES, is_handed_over_step
from sim.robots.specs import get_robot_spec

if TYPE_CHECKING:
    from storage.objectstore import ObjectStore

Progress = Callable[[str], None]


@dataclass
class _Run:
    """Included consecutive steps of one episode, being collected."""

    frames: list[TaskFrame] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)
    classes: list[int] = field(default_factory=list)
    proposals: list[np.ndarray] = field(default_factory=list)
    start: int = 0


def _inside(ranges: Sequence[Sequence[int]]) -> Callable[[int], bool]:
    return lambda step: any(int(a) <= step < int(b) for a, b in ranges)


def demonstrations_from_entry(path: str | os.PathLike[str], entry: Mapping[str, Any], task: str,
                              robot: str) -> list[Demonstration]:
    """The demonstrations of one manifest entry read from its recording at `path`."""
    from storage.recording import read_episode
    from storage.recording.interventions import pre_intervention_mask

    meta, steps_iter, events = read_episode(path)
    if meta.task != task or meta.robot != robot:
        raise DatasetError(f"{path}: a {meta.task} episode on {meta.robot}, not {task} on {robot}")
    spec = get_robot_spec(robot)
    try:
        arm = [meta.joint_names.index(n) for n in spec.arm_joint_names]
        hand = [meta.joint_names.index(n) for n in spec.hand_joint_names]
    except ValueError as exc:
        raise DatasetError(f"{path}: recording lacks a joint of {robot}: {exc}") from exc
    steps = list(steps_iter)
    pre = pre_intervention_mask(np.array([s.episode_step for s in steps], dtype=np.int64), events)
    inside = _inside(entry["ranges"])
    episode_id = str(entry["episode_id"])
    runs: list[_Run] = []
    command: np.ndarray | None = None
    target: str | None = None
    previous_step: int | None = None
    for step, in_window in zip(steps, pre, strict=True):
        action = np.asarray(step.action, dtype=np.float64)
        if (step.control_source == "hold" or not inside(step.episode_step)
                or is_handed_over_step(step.control_source, step.part_sources[1])):
            command, previous_step = action, None
            continue
        if previous_step is None or step.episode_step != previous_step + 1:
            runs.append(_Run(start=step.episode_step))
        run = runs[-1]
        objects = {k: np.asarray(v, dtype=np.float64) for k, v in step.object_poses.items()}
        target = target or _target_of(meta, objects, str(path))
        qpos = np.asarray(step.qpos, dtype=np.float64)
        run.frames.append(TaskFrame(qpos[arm], qpos[hand], np.asarray(step.ee_pose, np.float64),
                                    objects, target, step.points, command))
        run.actions.append(action)
        run.classes.append(int(step_class(step.control_source, bool(in_window), meta.mode)))
        proposal = step.policy_proposal
        usable = (step.control_source in HUMAN_SOURCES and proposal is not None
                  and np.shape(proposal) == action.shape)
        run.proposals.append(np.asarray(proposal, np.float64) if usable
                             else np.full(action.shape, np.nan))
        command, previous_step = action, step.episode_step
    object_id = str(meta.reset_options.get("object_id") or target or "")
    # Named by the recording's own episode id, as `policies.task.recorded` names its
    # demonstrations: the held-out split (a hash of it) and the clouds' sampling (seeded by
    # it) are then the same for an episode whichever reader trains on it.
    name = meta.episode_id or episode_id
    return [Demonstration(name if len(runs) == 1 else f"{name}@{run.start}",
                          f"storage:{meta.mode}", object_id, run.frames, np.stack(run.actions),
                          classes=np.asarray(run.classes, np.int8),
                          proposals=np.stack(run.proposals), split_group=name)
            for run in runs if run.frames]


def version_demonstrations(store: ObjectStore, manifest: Mapping[str, Any],
                           progress: Progress | None = None
                           ) -> tuple[list[Demonstration], dict[str, Any]]:
    """Every demonstration of a dataset version's `manifest`, and a description of them."""
    task, robot = str(manifest["task"]), str(manifest["robot"])
    entries = list(manifest.get("episodes", []))
    demos: list[Demonstration] = []
    with tempfile.TemporaryDirectory(prefix="tandem-version-") as tmp:
        for n, entry in enumerate(entries, start=1):
            local = store.get_file(entry["recording_key"], Path(tmp) / "episode.mcap")
            try:
                digest = hashlib.sha256(local.read_bytes()).hexdigest()
                if digest != entry["recording_sha256"]:
                    raise DatasetError(
                        f"the recording of episode {entry['episode_id']} "
                        f"({entry['recording_key']}) changed since the dataset was frozen "
                        f"(sha256 {digest[:12]}, frozen {entry['recording_sha256'][:12]}); "
                        "freeze a new version")
                demos += demonstrations_from_entry(local, entry, task, robot)
            finally:
                local.unlink(missing_ok=True)
            if progress is not None:
                progress(f"[policy] recordings read {n}/{len(entries)}: {len(demos)} "
                         "demonstrations")
    classes = (np.concatenate([d.classes for d in demos if d.classes is not None]) if demos
               else np.zeros(0, np.int8))
    return demos, {"source": "dataset", "task": task, "robot": robot,
                   "episodes": len(entries), "segments": len(demos),
                   "steps": int(sum(d.n_steps for d in demos)),
                   "steps_by_class": steps_by_class(classes)}
