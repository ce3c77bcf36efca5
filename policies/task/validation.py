"""Is a proposed action one the robot may execute? The reason it is not, or None.

The autonomy mode asks this of every task-policy proposal before it is applied: an invalid one
holds the step and hands the robot to the operator (``failure:policy_invalid``). Invalid:

- the wrong shape (not the robot's action vector);
- a NaN or an infinity anywhere;
- a joint target outside the robot's limits. `TaskPolicy.act` clips its actions to the limits,
  so its own proposals fail this only if they were non-finite; a target within `LIMIT_TOLERANCE`
  of a limit is inside (float32 round trips land a hair beyond);
- with the current joints given: an arm target further than `max_arm_step` from them, a jump no
  demonstration makes in one control step (the fastest operator moves a joint ~0.1 rad per step
  at 20 Hz; the default bound is several times that).
"""

from __future__ import annotations

import numpy as np

from sim.robots.specs import RobotSpec

LIMIT_TOLERANCE = 1e-5  # rad (m for the panda finger)
MAX_ARM_STEP = 0.5  # rad per control step, any arm joint


def invalid_reason(action: np.ndarray, spec: RobotSpec, current_arm_q: np.ndarray | None = None,
                   max_arm_step: float = MAX_ARM_STEP) -> str | None:
    """Why `action` must not be executed on `spec`'s robot, or None if it may."""
    a = np.asarray(action)
    if a.shape != (spec.action_dim,):
        return f"action has shape {a.shape}, {spec.name} takes ({spec.action_dim},)"
    if not np.issubdtype(a.dtype, np.number):
        return f"action is not numeric ({a.dtype})"
    a = a.astype(np.float64)
    bad = ~np.isfinite(a)
    if bad.any():
        names = [spec.action_joint_names[i] for i in np.flatnonzero(bad)]
        return f"non-finite target for {', '.join(names)}"
    low, high = spec.action_lower - LIMIT_TOLERANCE, spec.action_upper + LIMIT_TOLERANCE
    out = (a < low) | (a > high)
    if out.any():
        i = int(np.flatnonzero(out)[0])
        return (f"{spec.action_joint_names[i]} target {a[i]:.4f} outside its limits "
                f"[{spec.action_lower[i]:.4f}, {spec.action_upper[i]:.4f}]")
    if current_arm_q is not None:
        n_arm = len(spec.arm_joint_names)
        step = np.abs(a[:n_arm] - np.asarray(current_arm_q, dtype=np.float64))
        if step.max() > max_arm_step:
            i = int(step.argmax())
            return (f"{spec.arm_joint_names[i]} would jump {step[i]:.3f} rad in one step "
                    f"(at most {max_arm_step})")
    return None
