"""Demonstrations from the privileged scripted controller, in-process: development data only.

`tandem train policy --data sim` trains on these when no recordings are at hand (a fresh clone, a
test). The scripted controller (`sim.scripted`) reads the object's true pose and mesh and
follows a fixed grasp-lift-carry-place sequence; each seed is one attempt, and only the attempts
that succeed become demonstrations. Every step records what a session's recording would: the
joints, the end-effector and object poses, and the target's cloud as the depth camera sees it
(`Workcell.object_points`, 512 points like the recorder's default).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from policies.errors import DatasetError
from policies.task.dataset import Demonstration
from policies.task.features import TaskFrame
from sim.errors import SimError
from sim.pointcloud import PointCloudError
from sim.workcell import Observation, Workcell

Progress = Callable[[str], None]
RECORDED_POINTS = 512  # the recorder's default cloud size (server setting record_points)
MAX_STEPS = 600


def look(workcell: Workcell, rng: np.random.Generator, n: int = RECORDED_POINTS
         ) -> np.ndarray | None:
    """The target's cloud as the camera sees it now, or None while none of it is visible."""
    try:
        return workcell.object_points(n, rng=rng)
    except PointCloudError:
        return None


def frame_from_observation(obs: Observation, points: np.ndarray | None,
                           command: np.ndarray | None = None) -> TaskFrame:
    """An observation as a `TaskFrame`, with the joint targets in force (None: none yet)."""
    return TaskFrame(obs.arm_q, obs.hand_q, obs.ee_pose, dict(obs.objects), obs.target_object,
                     points, command)


def scripted_demonstration(workcell: Workcell, seed: int, max_steps: int = MAX_STEPS
                           ) -> Demonstration | None:
    """One scripted attempt from `seed`; the demonstration if it succeeded, else None."""
    from sim.scripted import ScriptedController

    obs = workcell.reset(seed)
    controller = ScriptedController(workcell)
    rng = np.random.default_rng(seed)
    frames: list[TaskFrame] = []
    actions: list[np.ndarray] = []
    for _ in range(max_steps):
        action = controller.act(obs)
        frames.append(frame_from_observation(obs, look(workcell, rng),
                                             actions[-1] if actions else None))
        actions.append(np.asarray(action, dtype=np.float64))
        obs = workcell.step(action)
        if obs.success:
            return Demonstration(f"scripted-{workcell.task}-{seed}", "scripted",
                                 obs.target_object, frames, np.stack(actions))
        if obs.failure is not None:
            return None
    return None


def scripted_demonstrations(task: str, robot: str, seeds: Sequence[int],
                            object_split: str = "train", progress: Progress | None = None,
                            wanted: int | None = None
                            ) -> tuple[list[Demonstration], dict[str, Any]]:
    """The successful scripted attempts over `seeds` (`wanted`: stop after that many), and a
    description of them. Which seeds the scripted controller solves is deterministic on one
    machine but not across CPUs (the physics' floating point), so a caller that needs a few
    demonstrations asks for them by count over a range of seeds, not by seed."""
    demos: list[Demonstration] = []
    tried: list[int] = []
    with Workcell(task, robot, object_split=object_split) as workcell:
        for n, seed in enumerate(seeds, start=1):
            tried.append(int(seed))
            try:
                demo = scripted_demonstration(workcell, int(seed))
            except SimError:
                demo = None  # a simulator failure is a failed attempt, not a broken run
            if demo is not None:
                demos.append(demo)
            done = wanted is not None and len(demos) >= wanted
            if progress is not None and (n % 10 == 0 or n == len(seeds) or done):
                progress(f"[policy] scripted attempts {n}/{len(seeds)}: {len(demos)} succeeded")
            if done:
                break
    if not demos:
        raise DatasetError(f"none of {len(tried)} scripted {task} attempts succeeded")
    return demos, {"source": "scripted", "task": task, "robot": robot,
                   "object_split": object_split, "attempts": len(tried),
                   "succeeded": len(demos), "seeds": tried}
