"""Autonomous success of a task policy in simulation, and what its uncertainty says about it.

Each rollout resets the workcell with a seed (the task draws the object, its pose and the goal
from it, as a session's episode does), then lets the policy drive every step, with no human and
no other policy, until the task succeeds, fails (object dropped off the table, out of reach),
the step limit passes (`MAX_STEPS`, 30 s at 20 Hz: two to three times a demonstration's length),
or the policy proposes an action `validate` refuses (``policy_invalid``). The policy sees what a
session's would: the robot's state, the objects' poses and the camera's cloud of the target.

Report on seeds that neither the demonstrations nor any tuning used; the command says which.
`uncertainty_summary` compares the ensemble's disagreement on the steps of failed and successful
rollouts: over whole rollouts, and over the last `WINDOW_STEPS` before a rollout's end (for a
failure, the steps before it was judged; for a success, before the goal held), and how well a
rollout's mean disagreement ranks failures above successes (AUROC).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from policies.errors import PolicyInputError
from policies.task.grasp_handoff import GraspHandoff, HandoffPhase
from policies.task.policy import TaskPolicy
from policies.task.sim_demos import look
from sim.errors import NonFiniteStateError
from sim.workcell import Workcell

Progress = Callable[[str], None]
MAX_STEPS = 600
WINDOW_STEPS = 40  # 2 s at 20 Hz


@dataclass(frozen=True)
class Rollout:
    """One autonomous attempt."""

    seed: int
    object_id: str
    success: bool
    steps: int
    failure: str | None  # task failure, "timeout", "policy_invalid: ...", "sim: ..."
    uncertainty: list[float] = field(default_factory=list)  # per step
    handoff_events: list[str] = field(default_factory=list)  # with a handoff, what it did
    grasp_steps: int = 0  # steps the grasp policy drove (the handoff's grasp phase)

    def as_dict(self) -> dict[str, object]:
        """JSON-able summary (the per-step uncertainty as its mean and max)."""
        u = np.asarray(self.uncertainty)
        return {"seed": self.seed, "object_id": self.object_id, "success": self.success,
                "steps": self.steps, "failure": self.failure,
                "uncertainty_mean": float(u.mean()) if u.size else None,
                "uncertainty_max": float(u.max()) if u.size else None,
                "handoff_events": self.handoff_events, "grasp_steps": self.grasp_steps}


def rollout(workcell: Workcell, policy: TaskPolicy, seed: int, max_steps: int = MAX_STEPS,
            handoff: GraspHandoff | None = None) -> Rollout:
    """One autonomous episode of `policy` from `seed`; with `handoff`, the task policy hands
    its grasps to the grasp policy (`policies.task.grasp_handoff`)."""
    obs = workcell.reset(seed)
    policy.reset()
    if handoff is not None:
        handoff.reset(seed)
    rng = np.random.default_rng([seed, 1])
    uncertainty: list[float] = []
    failure: str | None = "timeout"
    steps = 0
    applied: np.ndarray | None = None
    events: list[str] = []
    grasp_steps = 0
    while steps < max_steps:
        steps += 1
        points = look(workcell, rng)
        try:
            action, u = policy.act(obs, points, applied)
        except PolicyInputError as exc:
            failure = f"policy_input: {exc}"
            break
        uncertainty.append(u)
        if handoff is not None:
            step = handoff.step(obs, points, action, policy.last_closure)
            if step.event is not None:
                events.append(f"{steps}:{step.event}")
            if step.action is not None:
                action = step.action
            grasp_steps += step.phase == HandoffPhase.GRASP
        applied = action
        reason = policy.validate(action)
        if reason is not None:
            failure = f"policy_invalid: {reason}"
            break
        try:
            obs = workcell.step(action)
        except NonFiniteStateError as exc:
            failure = f"sim: {exc}"
            break
        if obs.success:
            failure = None
            break
        if obs.failure is not None:
            failure = obs.failure
            break
    return Rollout(seed, obs.target_object, failure is None, steps, failure, uncertainty,
                   events, grasp_steps)


def evaluate_policy(policy: TaskPolicy, seeds: Sequence[int], max_steps: int = MAX_STEPS,
                    object_split: str = "train", progress: Progress | None = None,
                    handoff: GraspHandoff | None = None) -> list[Rollout]:
    """One rollout per seed, in one workcell (`handoff`: see `rollout`)."""
    results: list[Rollout] = []
    with Workcell(policy.task, policy.robot, object_split=object_split) as workcell:
        policy.check_observation(workcell.reset(int(seeds[0])))
        for n, seed in enumerate(seeds, start=1):
            results.append(rollout(workcell, policy, int(seed), max_steps, handoff))
            if progress is not None:
                r = results[-1]
                progress(f"[policy] {n}/{len(seeds)} seed {seed} ({r.object_id}): "
                         + (f"[{' '.join(r.handoff_events)}] " if r.handoff_events else "")
                         + f"{'succeeded' if r.success else r.failure} in {r.steps} steps; "
                         f"{sum(x.success for x in results)}/{n} so far")
    return results


def _auroc(failures: Sequence[float], successes: Sequence[float]) -> float | None:
    """P(a failure's score > a success's), ties counting half (Mann-Whitney)."""
    if not failures or not successes:
        return None
    f = np.asarray(failures)[:, None]
    s = np.asarray(successes)[None, :]
    return float(((f > s).sum() + 0.5 * (f == s).sum()) / (f.size * s.size))


def handoff_summary(results: Sequence[Rollout]) -> dict[str, object]:
    """What the grasp hand-over did over `results`: grasps started, lifted and failed (by
    reason), releases, and the episodes it lifted in that succeeded."""
    counts = {"started": 0, "lifted": 0, "released": 0}
    failed: dict[str, int] = {}
    lifted_episodes = lifted_successes = 0
    for r in results:
        events = [e.split(":", 1)[1] for e in r.handoff_events]
        counts["started"] += events.count("grasp_started")
        counts["lifted"] += events.count("grasp_succeeded")
        counts["released"] += events.count("released")
        for e in events:
            if e.startswith("grasp_failed:"):
                why = e.split(":", 1)[1]
                failed[why] = failed.get(why, 0) + 1
        if "grasp_succeeded" in events:
            lifted_episodes += 1
            lifted_successes += r.success
    return {**counts, "failed": failed, "episodes_lifted": lifted_episodes,
            "episodes_lifted_succeeded": lifted_successes}


def uncertainty_summary(results: Sequence[Rollout], window: int = WINDOW_STEPS
                        ) -> dict[str, float | int | None]:
    """Disagreement on failed against successful rollouts (means over steps and rollouts)."""
    def steps(group: Sequence[Rollout], last: int | None = None) -> float | None:
        values = [u for r in group for u in (r.uncertainty[-last:] if last else r.uncertainty)]
        return float(np.mean(values)) if values else None

    wins = [r for r in results if r.success]
    losses = [r for r in results if not r.success]
    return {
        "successes": len(wins), "failures": len(losses),
        "mean_success_steps": steps(wins), "mean_failure_steps": steps(losses),
        "mean_success_last_window": steps(wins, window),
        "mean_failure_last_window": steps(losses, window),
        "window_steps": window,
        "auroc_episode_mean": _auroc([float(np.mean(r.uncertainty)) for r in losses],
                                     [float(np.mean(r.uncertainty)) for r in wins]),
    }
