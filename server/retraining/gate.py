"""The promotion gate: a new task-policy version against the promoted one, on the same seeds.

Both run autonomously (interventions off: no human, no detector hands over) on the fixed gate
seeds (`RetrainSettings.gate_seeds`, never trained on), one episode per seed, in one workcell,
as `tandem eval policy` runs them (`policies.task.evaluation.rollout`), and, as autonomy
sessions run them by default, handing their grasps to the grasp policy
(`RetrainSettings.gate_grasp_handoff`; the same grasp policy on both sides); an episode in which a
policy raises (a broken network's NaNs in the pose fit) is a failed episode of that policy, not
a failed gate. The comparison is paired: the same
seed gives both policies the same object, pose and goal, so the figures say on which seeds
only one of them succeeded. The rule: promote if the candidate's success rate is at least the
incumbent's minus the margin (`gate_margin`; 0: at least as good). Either way both sets of
figures are kept (the job's result and the release history).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

RULE = "candidate success rate >= incumbent success rate - margin"

Progress = Callable[[str], None]


@dataclass(frozen=True)
class GateDecision:
    promote: bool
    reason: str
    figures: dict[str, Any]


def _side(label: str, outcomes: Sequence[dict[str, Any]]) -> dict[str, Any]:
    successes = sum(bool(o["success"]) for o in outcomes)
    return {"label": label, "successes": successes, "episodes": len(outcomes),
            "success_rate": successes / len(outcomes) if outcomes else 0.0,
            "per_seed": [{"seed": o["seed"], "object_id": o.get("object_id"),
                          "success": bool(o["success"]),
                          "failure": o.get("failure"), "steps": o.get("steps")}
                         for o in outcomes]}


def decide(candidate_label: str, candidate: Sequence[dict[str, Any]], incumbent_label: str,
           incumbent: Sequence[dict[str, Any]], margin: float) -> GateDecision:
    """The rule applied to two sets of per-seed outcomes (``seed``, ``success``, ...) on the
    same seeds."""
    seeds_a = [o["seed"] for o in candidate]
    seeds_b = [o["seed"] for o in incumbent]
    if seeds_a != seeds_b or not seeds_a:
        raise ValueError(f"a paired gate needs the same non-empty seeds on both sides; got "
                         f"{seeds_a} and {seeds_b}")
    new, old = _side(candidate_label, candidate), _side(incumbent_label, incumbent)
    pairs = list(zip(candidate, incumbent, strict=True))
    figures = {"rule": RULE, "margin": margin, "seeds": seeds_a, "candidate": new,
               "incumbent": old,
               "only_candidate": sum(bool(a["success"]) and not b["success"] for a, b in pairs),
               "only_incumbent": sum(bool(b["success"]) and not a["success"] for a, b in pairs)}
    promote = new["success_rate"] >= old["success_rate"] - margin - 1e-12
    verdict = "at least as good as" if promote else "a regression from"
    reason = (f"{candidate_label} {new['successes']}/{new['episodes']} vs {incumbent_label} "
              f"{old['successes']}/{old['episodes']} on the gate seeds (margin {margin:g}): "
              f"{verdict} the promoted version")
    return GateDecision(promote, reason, figures)


def run_gate(candidate_path: Path, candidate_label: str, incumbent_path: Path,
             incumbent_label: str, *, task: str, robot: str, seeds: Sequence[int],
             margin: float, max_steps: int, grasp_path: Path | None = None,
             grasp_label: str | None = None, progress: Progress | None = None
             ) -> GateDecision:
    """Evaluate both checkpoints on `seeds` and apply the rule; with `grasp_path`, both hand
    their grasps to that grasp policy (`grasp_label`, kept in the figures)."""
    from policies.runtime import limit_torch_threads
    from policies.task.evaluation import rollout
    from policies.task.grasp_handoff import load_grasp_handoff
    from policies.task.policy import TaskPolicy
    from sim.workcell import Workcell

    limit_torch_threads(1)
    handoff = (load_grasp_handoff(str(grasp_path), robot) if grasp_path is not None else None)
    outcomes = []
    with Workcell(task, robot) as workcell:
        for label, path in ((candidate_label, candidate_path),
                            (incumbent_label, incumbent_path)):
            policy = TaskPolicy.load(path, task, robot)
            policy.check_observation(workcell.reset(int(seeds[0])))
            side = []
            for n, seed in enumerate(seeds, start=1):
                try:
                    result = rollout(workcell, policy, int(seed), max_steps,
                                     handoff).as_dict()
                except Exception as exc:  # a policy that breaks fails that episode, no more
                    result = {"seed": int(seed), "success": False, "steps": None,
                              "failure": f"error: {type(exc).__name__}: {exc}"}
                side.append(result)
                if progress is not None:
                    progress(f"{label}: {n}/{len(seeds)} seed {seed}: "
                             f"{'succeeded' if result['success'] else result['failure']}")
            outcomes.append(side)
    decision = decide(candidate_label, outcomes[0], incumbent_label, outcomes[1], margin)
    if handoff is None:
        return GateDecision(decision.promote, decision.reason,
                            {**decision.figures, "grasp_handoff": None})
    version = grasp_label or handoff.version
    return GateDecision(decision.promote, f"{decision.reason}; grasps handed to {version}",
                        {**decision.figures, "grasp_handoff": version})
