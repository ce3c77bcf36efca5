"""Force-controller grasps generated in simulation: the parametric half of the hybrid dataset.

Each episode is one tactile trial (`policies.hand.trial`) with the force controller on the hand:
the scripted arm approaches a train-split object, the controller closes, the arm lifts, holds
and shakes. Only trials that kept the object to the end become sequences (behaviour cloning of
the grasps that worked, the controller's own failures left out), from the trigger to the end.
Seeds are the caller's: keep them apart from the seeds the tactile test reports on.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from policies.errors import DatasetError
from policies.hand.dataset import HandDataset, HandSequence
from policies.hand.features import feature_vector
from policies.hand.force_controller import ForceController, ForceControllerConfig
from policies.hand.interface import HandPhase
from policies.hand.trial import TrialResult, TrialSteps, run_trial

Progress = Callable[[str], None]
GRIPPING = (str(HandPhase.CLOSING), str(HandPhase.HOLDING))


def sequence_from_trial(result: TrialResult, source: str, episode_id: str) -> HandSequence:
    """The gripping steps of a recorded trial as a training sequence."""
    steps = result.steps
    if steps is None:
        raise DatasetError(f"{episode_id}: the trial was not recorded")
    keep = [i for i, phase in enumerate(steps.phase) if phase in GRIPPING]
    if not keep:
        raise DatasetError(f"{episode_id}: the hand never gripped")
    return HandSequence(episode_id, source, result.object_id, *_arrays(steps, keep))


def _arrays(steps: TrialSteps, keep: list[int]) -> tuple[np.ndarray, np.ndarray]:
    q = np.stack([steps.q[i] for i in keep])
    features = feature_vector(q, np.stack([steps.effort[i] for i in keep]),
                              np.stack([steps.tip_forces[i] for i in keep]))
    deltas = np.stack([steps.targets[i] for i in keep]) - q
    return features, deltas


def force_controller_dataset(object_ids: Sequence[str], seeds: Sequence[int],
                             config: ForceControllerConfig | None = None,
                             robot: str = "xarm7_ability", task: str = "pick_place",
                             progress: Progress | None = None,
                             approach: str = "scripted") -> HandDataset:
    """One trial per (object, seed) pair, zipped, the hand brought by `approach`; the
    successful ones as sequences."""
    from sim.workcell import Workcell

    if len(object_ids) != len(seeds):
        raise DatasetError(f"{len(object_ids)} objects for {len(seeds)} seeds")
    controller = ForceController(robot, config)
    sequences: list[HandSequence] = []
    with Workcell(task, robot) as workcell:
        for n, (object_id, seed) in enumerate(zip(object_ids, seeds, strict=True), start=1):
            result = run_trial(workcell, controller, seed, object_id, record=True,
                               approach=approach)
            if result.held_at_end:
                sequences.append(sequence_from_trial(
                    result, "force-controller", f"sim-{approach}-{object_id}-{seed}"))
            if progress is not None and (n % 10 == 0 or n == len(seeds)):
                progress(f"[hand] force-controller trials ({approach}) {n}/{len(seeds)}: "
                         f"{len(sequences)} kept the object")
    if not sequences:
        raise DatasetError(f"none of {len(seeds)} force-controller trials ({approach}) kept "
                           f"its object")
    return HandDataset(sequences, {
        "source": "force-controller", "controller": controller.version, "task": task,
        "robot": robot, "approach": approach, "trials": len(seeds), "kept": len(sequences),
        "objects": sorted(set(object_ids)), "seeds": [int(s) for s in seeds]})
