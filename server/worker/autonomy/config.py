"""Every parameter of the ``autonomy`` mode's take-over detection, in one place.

The defaults are what a session runs (`WorkerConfig.autonomy`); tests and evaluations pass their
own. Distances are metres in the robot's base frame, times seconds of simulated time (a control
step is 1 / control_hz of it), angles radians.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace

from server.worker.assist.gestures import TAKEOVER_MOTION_M


@dataclass(frozen=True)
class AutonomyConfig:
    detectors: bool = True
    """False: no failure detector hands over (the policy runs until the episode ends: an
    evaluation's interventions-off arm, `tandem eval autonomy`); a proposal `TaskPolicy.validate`
    refuses still holds and hands over (``policy_invalid``), since it must never run."""

    grasp_handoff: bool = True
    """The task policy hands its grasps to the grasp policy (`policies.task.grasp_handoff`)
    when the session has one; False: the task policy grasps itself."""

    # --- take-over by the operator's motion (the assisted modes' detector, same deadzone)
    takeover_motion_m: float = TAKEOVER_MOTION_M
    """The clutched device moving this far (device metres) while the policy runs takes over."""

    # --- object dropped: it was held (lifted near the hand), then fell or left the hand
    lift_m: float = 0.03
    """The target this far above where it rested at the episode's start counts as lifted."""
    held_within_m: float = 0.12
    """... and as held while it is also this close to the end effector."""
    fallen_below_m: float = 0.015
    """A held object back below this height above its resting one has fallen ..."""
    left_hand_m: float = 0.20
    """... and one this far from the end effector has left the hand ..."""
    at_goal_m: float = 0.075
    """... unless it is this close to its goal horizontally: let go over the goal, it is a
    placement, not a drop (pick_place's box is 7.5 cm from its centre to each inner wall, and a
    released object is still in the air over it when it leaves the hand)."""

    # --- no task progress
    no_progress_s: float = 10.0
    """No improvement of the target-to-goal distance for this long hands over."""
    progress_m: float = 0.01
    """What counts as an improvement of that distance."""

    # --- collision or joint limit
    joint_limit_margin: float = 0.01
    """An arm joint measured this close to one of its limits hands over (``joint_limit``)."""
    blocked_error_rad: float = 0.25
    """An arm joint this far from its target ... (the position-controlled arm is blocked: it
    pushes against something, ``collision``) ..."""
    blocked_s: float = 0.5
    """... for this long."""

    # --- policy uncertainty (ThriftyDAgger's novelty): threshold from an intervention budget
    uncertainty_threshold: float | None = None
    """Hand over when the ensemble's disagreement exceeds this. None: the checkpoint's
    ``uncertainty_threshold`` metadata if it has one, else `DEFAULT_UNCERTAINTY_THRESHOLD`
    (`server.worker.autonomy.budget` computes one from held-out rollouts for a budget)."""
    uncertain_steps: int = 3
    """... on this many consecutive steps (one noisy step is not a novel state)."""

    # --- the episode's bookkeeping
    pre_intervention_s: float = 0.75
    """The steps this long before a take-over are its pre-intervention window (Sirius)."""
    no_correction_s: float = 30.0
    """Control handed to an operator who never drives (the robot holds) for this long ends the
    episode ``failed`` with reason ``no_correction``."""


DEFAULT_UNCERTAINTY_THRESHOLD = 1.0
"""The members disagree by as much as the demonstrations vary (`policies.task.uncertainty`):
the fallback when neither the session nor the checkpoint says."""


def autonomy_config(overrides: Mapping[str, object] | None) -> AutonomyConfig:
    """`AutonomyConfig` with `overrides` (a session's ``autonomy`` at creation) in place of the
    defaults; a `ValueError` naming the field for an unknown name or a value of the wrong kind
    (a number for a number, true/false for ``detectors``, a count for ``uncertain_steps``)."""
    defaults = AutonomyConfig()
    known = {f.name: getattr(defaults, f.name) for f in fields(AutonomyConfig)}
    values: dict[str, object] = {}
    for name, value in (overrides or {}).items():
        if name not in known:
            raise ValueError(f"unknown autonomy setting {name!r}; known: {', '.join(known)}")
        default = known[name]
        if isinstance(default, bool) or name == "detectors":
            ok = isinstance(value, bool)
        elif name == "uncertain_steps":
            ok = isinstance(value, int) and not isinstance(value, bool) and value >= 1
        else:
            ok = (isinstance(value, int | float) and not isinstance(value, bool)
                  and math.isfinite(value))
        if not ok:
            raise ValueError(f"autonomy setting {name!r} cannot be {value!r}")
        values[name] = (float(value) if isinstance(value, int | float) and not isinstance(
            value, bool) and (isinstance(default, float) or default is None) else value)
    return replace(defaults, **values)  # type: ignore[arg-type]
