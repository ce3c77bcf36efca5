"""Teleop kinematics: operator motion -> robot joint targets.

- `ik`: differential IK of the arm (Pink on Pinocchio, eq. (1) of Neural Teleop).
- `clutch`: clutch-relative mapping of a tracked controller/wrist to an EE target.
- `hand_keypoints`: the 21-keypoint hand convention and device joint-set conversions.
- `retarget`: 21 keypoints -> Ability-hand joints (dex-retargeting's vector optimizer).
- `trigger`: analogue trigger -> hand closure posture or gripper opening.
- `synthetic_hand`: a parametric human hand (21 keypoints) for tests, benchmarks and demos.
- `transforms`: 4x4 pose helpers and quaternion ([w, x, y, z]) conversions.
- `errors`: `TeleopError` (a `sim.errors.SimError`) and its subclasses.

Import the submodules directly; this package imports nothing heavy on purpose.
"""
