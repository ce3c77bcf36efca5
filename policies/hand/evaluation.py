"""The tactile test (DexGrasp Copilot's Table II) in simulation.

Each trial (`policies.hand.trial`): the scripted arm brings the open hand to an object, the hand
policy closes on the trigger, the arm lifts it, holds still for 3 s, then holds 10 s more while
the arm is shaken by a seeded perturbation (`sim.scripted.hand_trial.Shake`). Success: the object
is still in the hand at the end (and was after the still hold).

"The object's point cloud withheld": in the seed the camera is occluded for the last 10 s, so
the policy must hold by touch alone. Here no hand policy ever has vision: the policies see only
the hand's joints, efforts and fingertip forces, and the arm script reads the object's pose
once, before the approach, and never again; nothing computes the object's cloud at all. The
withheld stage is therefore exactly the shaken stage, held by touch (or, for the no-force
condition, by nothing but the joint senses).

Conditions, each on the same (object, seed) plan:

- ``no-force``: the force controller with its fingertip forces zeroed, i.e. the open-loop
  closure: every step each finger is pushed `c` past where it is, contact or not;
- ``resultant-force``: the force controller, eq. 1 on each fingertip's net (resultant) force;
- ``learned``: the GRU hand policy (joints, efforts and fingertip forces);
- ``learned-no-force``: the GRU with its force inputs zeroed (an extra ablation).

The plan walks the objects of a split round-robin with consecutive seeds; report on the
held-out split with seeds no tuning or training run used (`tandem eval hand-tactile`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from policies.errors import PolicyConfigError
from policies.hand.conditions import CONDITIONS, DEFAULT_CONDITIONS
from policies.hand.force_controller import ForceController, ForceControllerConfig
from policies.hand.interface import HandPolicy
from policies.hand.trial import SensingFilter, TrialResult, run_trial, without_forces
from sim.scripted.hand_trial import GraspSource

Progress = Callable[[str], None]


@dataclass(frozen=True)
class ConditionResult:
    """All trials of one condition."""

    condition: str
    policy: str  # what ran: the controller's constants or the checkpoint version
    trials: list[TrialResult] = field(default_factory=list)

    @property
    def successes(self) -> int:
        """Trials that kept the object to the end."""
        return sum(t.held_at_end for t in self.trials)

    @property
    def grasped(self) -> int:
        """Trials that still held the object after the still hold (before the shake)."""
        return sum(t.held_after_hold for t in self.trials)

    def as_dict(self) -> dict[str, object]:
        """JSON-able summary (per-trial outcomes included)."""
        return {
            "condition": self.condition, "policy": self.policy, "trials": len(self.trials),
            "successes": self.successes, "grasped": self.grasped,
            "per_trial": [{"object_id": t.object_id, "seed": t.seed,
                           "held_after_hold": t.held_after_hold, "held_at_end": t.held_at_end,
                           "mean_grip_force": round(t.mean_grip_force, 2),
                           "held_commands": t.held_commands, "failure": t.failure}
                          for t in self.trials],
        }


def tactile_plan(split: str, trials: int, first_seed: int) -> list[tuple[str, int]]:
    """(object id, seed) per trial: the split's objects round-robin, seeds counting up."""
    from sim.objects.catalog import objects_in_split

    if trials < 1:
        raise PolicyConfigError(f"need at least one trial, got {trials}")
    objects = [o.object_id for o in objects_in_split(split)]  # type: ignore[arg-type]
    return [(objects[i % len(objects)], first_seed + i) for i in range(trials)]


def condition_policy(condition: str, robot: str, controller: ForceControllerConfig,
                     checkpoint: str | os.PathLike[str] | None
                     ) -> tuple[HandPolicy, SensingFilter | None]:
    """The policy a condition runs and what it zeroes."""
    if condition not in CONDITIONS:
        raise PolicyConfigError(f"unknown condition {condition!r}; use {', '.join(CONDITIONS)}")
    if condition.startswith("learned"):
        from policies.hand.learned import LearnedHandPolicy

        policy: HandPolicy = LearnedHandPolicy.load(checkpoint, robot)
    else:
        policy = ForceController(robot, controller)
    return policy, without_forces if condition.endswith("no-force") else None


def run_tactile_test(plan: Sequence[tuple[str, int]],
                     conditions: Sequence[str] = DEFAULT_CONDITIONS,
                     controller: ForceControllerConfig | None = None,
                     checkpoint: str | os.PathLike[str] | None = None,
                     robot: str = "xarm7_ability", task: str = "pick_place",
                     progress: Progress | None = None,
                     approach: str | GraspSource = "scripted") -> list[ConditionResult]:
    """Every condition over the same `plan`, in one workcell, the hand brought to each object
    by `approach` (the test's own: the scripted grasp pose)."""
    from sim.workcell import Workcell

    controller = controller or ForceControllerConfig()
    # Build every policy first: a missing checkpoint fails before any simulation.
    policies = [(c, *condition_policy(c, robot, controller, checkpoint)) for c in conditions]
    results = []
    with Workcell(task, robot) as workcell:
        for condition, policy, sensing_filter in policies:
            result = ConditionResult(condition, policy.version)
            for n, (object_id, seed) in enumerate(plan, start=1):
                result.trials.append(run_trial(workcell, policy, seed, object_id,
                                               sensing_filter=sensing_filter,
                                               approach=approach))
                if progress is not None and (n % 10 == 0 or n == len(plan)):
                    progress(f"[tactile] {condition}: {n}/{len(plan)} trials, "
                             f"{result.successes} kept the object")
            results.append(result)
    return results
