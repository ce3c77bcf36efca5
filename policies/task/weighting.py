"""How often each training step is sampled: intervention-first (IWR), Sirius-style, uniform.

Every step of a dataset version is one of four classes, from its recorded control source and
whether it lies in a take-over's pre-intervention window:

- ``DEMO``: a human (or the grasp or hand policy serving them) drove it outside autonomy's
  corrections: teleoperation and the assisted modes;
- ``ROBOT``: the task policy drove it (``policy:task``), outside any window;
- ``INTERVENTION``: the human's correction (``human:correction``, and in ``autonomy`` the
  grasp policy's steps of a grasp the correction handed to it);
- ``PRE_INTERVENTION``: the task policy drove it in the last seconds before a take-over (the
  behaviour the human stepped in to stop).

A scheme gives each step a probability; an epoch draws as many steps as the data has, with
replacement, by those probabilities (`policies.training.train_epochs`'s sampler):

- ``iwr`` (the default; Mandlekar et al., Intervention Weighted Regression): the intervention
  steps together carry half the sampling mass and every other step shares the other half, so a
  few corrections weigh as much as the rest of the data however little of it they are;
- ``sirius`` (after Liu et al., Sirius): IWR's half for the interventions, and within the other
  half a pre-intervention step weighs `SIRIUS_PRE_INTERVENTION` (0.1) of a demonstration's or an
  autonomous step's: the policy's behaviour just before a human had to step in is kept, but
  barely imitated;
- ``uniform``: every step alike (plain behaviour cloning: each step once per epoch).

With no intervention step, ``iwr`` is ``uniform`` (there is nothing to put first) and ``sirius``
only down-weights the windows; with nothing but interventions every scheme is uniform.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Literal

import numpy as np

from policies.errors import PolicyConfigError
from protocol.vocabulary import is_correction_step

Weighting = Literal["iwr", "sirius", "uniform"]
WEIGHTINGS: tuple[Weighting, ...] = ("iwr", "sirius", "uniform")
INTERVENTION_MASS = 0.5
SIRIUS_PRE_INTERVENTION = 0.1


class StepClass(IntEnum):
    """A training step's class (stored per sample as int8)."""

    DEMO = 0
    ROBOT = 1
    INTERVENTION = 2
    PRE_INTERVENTION = 3


def step_class(source: str, pre_intervention: bool, mode: str) -> StepClass:
    """The class of a step recorded under `source` in a `mode` episode."""
    if is_correction_step(mode, source):
        return StepClass.INTERVENTION
    if source == "policy:task":
        return StepClass.PRE_INTERVENTION if pre_intervention else StepClass.ROBOT
    return StepClass.DEMO


def sampling_weights(classes: np.ndarray, scheme: Weighting) -> np.ndarray:
    """(S,) float64 probabilities summing to 1 for steps of `classes` under `scheme`."""
    if scheme not in WEIGHTINGS:
        raise PolicyConfigError(f"unknown weighting {scheme!r}; one of {', '.join(WEIGHTINGS)}")
    classes = np.asarray(classes)
    n = len(classes)
    if n == 0:
        raise PolicyConfigError("no steps to weigh")
    per_step = np.ones(n, dtype=np.float64)
    if scheme == "sirius":
        per_step[classes == StepClass.PRE_INTERVENTION] = SIRIUS_PRE_INTERVENTION
    intervention = classes == StepClass.INTERVENTION
    if scheme != "uniform" and intervention.any() and not intervention.all():
        others = ~intervention
        per_step[intervention] *= INTERVENTION_MASS / per_step[intervention].sum()
        per_step[others] *= (1.0 - INTERVENTION_MASS) / per_step[others].sum()
    return per_step / per_step.sum()


def mass_by_class(weights: np.ndarray, classes: np.ndarray) -> dict[str, float]:
    """The share of the sampling mass on each class present (for the run's report)."""
    return {c.name.lower(): float(weights[classes == c].sum()) for c in StepClass
            if np.any(classes == c)}


def steps_by_class(classes: np.ndarray) -> dict[str, int]:
    """How many steps of each class present."""
    return {c.name.lower(): int(np.sum(classes == c)) for c in StepClass if np.any(classes == c)}
