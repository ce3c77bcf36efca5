"""Neural Teleop Table II in simulation: grasp success on held-out objects, fully autonomous
(from the robot's rest pose) and shared (from a simulated operator's pre-grasp), for the CVAE
grasp policy and the top-down heuristic.

Each trial: reset the task with the object at a seeded pose, observe the camera's cloud, choose
a grasp (the policy picks the feasible candidate nearest the operator's hand, the scorer's rating
breaking near-ties, see `policies.grasp.policy`; in autonomous mode the "operator's hand" is the
robot's current palm pose), execute approach -> close -> lift.

`successes` counts first attempts only (Table II's figure). With `retries > 0` a failed first
attempt is also retried closed-loop, and counted apart in `successes_with_retry`: the failure is
detected from the camera alone (the object's cloud has not risen `success_height`), the hand
opens and rises, the policy proposes again on the new cloud, and the executor runs again. Every
outcome is judged the same way (object risen 5 cm and near the palm).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
import torch

from policies.errors import NoFeasibleGraspError
from policies.geometry import pose7_to_matrix
from policies.grasp.executor import ExecutorConfig, GraspExecutor
from policies.grasp.heuristic import top_down_grasp
from policies.grasp.operator_pregrasp import OperatorPregraspModel, operator_pregrasp
from policies.grasp.policy import GraspPolicy
from policies.grasp.reach import settle_with_arm_ik
from policies.grasp.scene import reset_for_grasping
from policies.grasp.synthesis import place_robot
from sim.errors import SimError

if TYPE_CHECKING:
    from sim.workcell import Workcell

Mode = Literal["autonomous", "shared"]
Method = Literal["cvae", "heuristic"]
Progress = Callable[[str], None]


@dataclass
class GraspEvaluation:
    """Success counts of one method in one mode."""

    method: str
    mode: str
    operator: str | None = None  # shared mode: the simulated operator's style (operator_pregrasp)
    trials: int = 0
    successes: int = 0
    per_object: dict[str, list[int]] = field(default_factory=dict)  # id -> [successes, trials]
    failures: dict[str, int] = field(default_factory=dict)  # reason -> count
    choose_ms: list[float] = field(default_factory=list)  # time to pick a grasp, per trial
    seconds: float = 0.0
    retries: int = 0  # closed-loop retries allowed after a failed first attempt
    successes_with_retry: int = 0  # trials lifted at the first attempt or a retry
    retried: int = 0  # trials that needed a retry

    @property
    def success_rate_with_retry(self) -> float:
        """Fraction of trials lifted within `retries` closed-loop retries."""
        return self.successes_with_retry / self.trials if self.trials else 0.0

    @property
    def success_rate(self) -> float:
        """Fraction of trials that lifted the object."""
        return self.successes / self.trials if self.trials else 0.0

    def as_dict(self) -> dict:
        """Plain data for JSON output (choose_ms summarised)."""
        out = asdict(self)
        out["success_rate"] = self.success_rate
        out["success_rate_with_retry"] = self.success_rate_with_retry
        out["choose_ms"] = {
            "median": float(np.median(self.choose_ms)) if self.choose_ms else None,
            "max": float(np.max(self.choose_ms)) if self.choose_ms else None,
        }
        return out


def _start_from_operator(workcell: Workcell, executor: GraspExecutor, points: np.ndarray,
                         rng: np.random.Generator, model: OperatorPregraspModel,
                         wrist: np.ndarray) -> bool:
    """Put the arm where a simulated operator brought it (`wrist`: the palm's rotation as the
    reach started); False if that pose is unreachable."""
    pose = operator_pregrasp(points, rng, model, wrist=wrist)
    solution = settle_with_arm_ik(
        executor.ik, pose, np.asarray(workcell.spec.rest_arm_q, dtype=np.float64), executor.dt
    )
    if not solution.converged:
        return False
    place_robot(workcell, solution.q, np.asarray(workcell.spec.rest_hand_q, dtype=np.float64))
    return True


def _camera_sees_a_lift(workcell: Workcell, before: np.ndarray, rise: float,
                        rng: np.random.Generator) -> bool:
    """Run-time failure detection: has the object's cloud risen `rise` above `before`? An
    object the camera no longer sees is taken to be in the hand."""
    from sim.errors import SimError

    try:
        after = workcell.object_points(128, rng=rng)
    except SimError:
        return True
    if len(after) == 0:
        return True
    return float(np.median(after[:, 2]) - np.median(before[:, 2])) >= rise


def _open_and_rise(workcell: Workcell, executor: GraspExecutor, height: float = 0.1,
                   steps: int = 20) -> None:
    """Let go and lift the open hand clear of the object before trying again."""
    obs = workcell.observe()
    palm = pose7_to_matrix(obs.ee_pose)
    palm[2, 3] += height
    hand = np.asarray(workcell.spec.rest_hand_q, dtype=np.float64)
    for _ in range(steps):
        obs = workcell.step(np.concatenate([executor.ik.step(obs.arm_q, palm, executor.dt), hand]))


def _choose(method: Method, policy: GraspPolicy | None, points: np.ndarray, obs, k: int, seed: int):
    if method == "heuristic":
        return top_down_grasp(points)
    generator = torch.Generator().manual_seed(seed)
    return policy.propose(  # type: ignore[union-attr]
        points, pose7_to_matrix(obs.ee_pose), k=k, arm_q=obs.arm_q, generator=generator
    ).grasp


def evaluate_grasping(
    workcell: Workcell,
    object_ids: Sequence[str],
    method: Method,
    mode: Mode,
    policy: GraspPolicy | None = None,
    trials_per_object: int = 5,
    seed: int = 0,
    k: int = 128,
    executor_config: ExecutorConfig | None = None,
    operator_model: OperatorPregraspModel | None = None,
    progress: Progress | None = None,
    retries: int = 0,
) -> GraspEvaluation:
    """Run `trials_per_object` seeded trials on each object; returns the success counts
    (first attempts, and with up to `retries` closed-loop retries, see the module docstring)."""
    if method == "cvae" and policy is None:
        raise ValueError("method 'cvae' needs a GraspPolicy")
    started = time.perf_counter()
    operator_model = operator_model or OperatorPregraspModel()
    result = GraspEvaluation(method, mode,
                             operator=operator_model.style if mode == "shared" else None,
                             retries=retries)
    executor = GraspExecutor(workcell, config=executor_config or ExecutorConfig())
    for index, object_id in enumerate(object_ids):
        wins = played = 0
        for trial in range(trials_per_object):
            trial_seed = 50_000 + seed * 10_007 + index * 101 + trial
            rng = np.random.default_rng(trial_seed)
            obs = reset_for_grasping(workcell, trial_seed, object_id)
            points = workcell.object_points(256, rng=rng)
            if mode == "shared" and not _start_from_operator(
                    workcell, executor, points, rng, operator_model,
                    pose7_to_matrix(obs.ee_pose)[:3, :3]):
                continue  # an unreachable operator pose is not a grasp trial
            played += 1
            result.trials += 1
            obs = workcell.observe()
            tic = time.perf_counter()
            try:
                grasp = _choose(method, policy, points, obs, k, trial_seed)
            except NoFeasibleGraspError:
                failures = result.failures
                failures["no_feasible_grasp"] = failures.get("no_feasible_grasp", 0) + 1
                continue
            result.choose_ms.append((time.perf_counter() - tic) * 1000)
            start_z = float(obs.objects[obs.target_object][2])
            outcome = executor.execute(grasp)
            if outcome.success:
                wins += 1
                result.successes += 1
                result.successes_with_retry += 1
                continue
            result.failures[outcome.reason] = result.failures.get(outcome.reason, 0) + 1
            if retries:
                result.retried += 1
            before = points
            for attempt in range(1, retries + 1):
                if _camera_sees_a_lift(workcell, before, executor.config.success_height, rng):
                    break  # the camera cannot tell this failure from a lift: no retry
                _open_and_rise(workcell, executor)
                obs = workcell.observe()
                try:
                    before = workcell.object_points(256, rng=rng)
                    grasp = _choose(method, policy, before, obs, k, trial_seed + 7919 * attempt)
                except (NoFeasibleGraspError, SimError):
                    break
                executor.execute(grasp)
                if executor.judge(workcell.observe(), obs.target_object, start_z).success:
                    result.successes_with_retry += 1
                    break
        result.per_object[object_id] = [wins, played]
        if progress is not None:
            progress(f"[eval:{method}:{mode}] {object_id}: {wins}/{played}")
    result.seconds = time.perf_counter() - started
    return result
