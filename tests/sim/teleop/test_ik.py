"""ArmIK: tracking a scripted 6-DoF path (checked by SAPIEN's FK), limits, Jacobian, bad input."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from sim.teleop.errors import InvalidJointsError, InvalidPoseError, TeleopError
from sim.teleop.ik import ArmIK, IKConfig
from sim.teleop.transforms import make_pose, rotation_angle

POSITION_TOLERANCE_M = 0.005
ORIENTATION_TOLERANCE_DEG = 2.0


def _rotation(axis: tuple[float, float, float], degrees: float) -> np.ndarray:
    axis_array = np.asarray(axis, dtype=np.float64)
    return pin.exp3(axis_array / np.linalg.norm(axis_array) * np.deg2rad(degrees))


def _waypoints(start: np.ndarray) -> list[np.ndarray]:
    """A 6-DoF path around `start`: translations up to 8 cm combined with rotations about
    different axes, each expressed in the base frame (offset applied at the EE origin)."""
    moves = [
        ((0.05, 0.0, 0.0), (0.0, 0.0, 1.0), 0.0),
        ((0.05, 0.06, 0.0), (0.0, 0.0, 1.0), 25.0),
        ((0.0, 0.06, -0.05), (1.0, 0.0, 0.0), 20.0),
        ((-0.04, -0.03, 0.04), (0.0, 1.0, 0.0), -20.0),
        ((0.02, -0.05, -0.03), (1.0, 1.0, 1.0), 30.0),
    ]
    return [
        make_pose(_rotation(axis, degrees) @ start[:3, :3], start[:3, 3] + np.asarray(offset))
        for offset, axis, degrees in moves
    ]


def _interpolate(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    delta = pin.log3(b[:3, :3] @ a[:3, :3].T)
    return make_pose(pin.exp3(s * delta) @ a[:3, :3], (1 - s) * a[:3, 3] + s * b[:3, 3])


def _pose_errors(actual: np.ndarray, target: np.ndarray) -> tuple[float, float]:
    position_error = float(np.linalg.norm(actual[:3, 3] - target[:3, 3]))
    angle_error = np.rad2deg(rotation_angle(actual[:3, :3].T @ target[:3, :3]))
    return position_error, float(angle_error)


def test_follows_scripted_6dof_path_checked_by_sapien_fk(robot_name: str, sapien_fk) -> None:
    ik = ArmIK.for_robot(robot_name)
    dt = ik.spec.control_dt
    q = np.asarray(ik.spec.rest_arm_q, dtype=np.float64)
    previous = sapien_fk.link_pose(q)
    for waypoint in _waypoints(previous):
        # Move the target along the segment over one second, then hold it for two.
        moving_steps, holding_steps = int(1.0 / dt), int(2.0 / dt)
        for k in range(moving_steps + holding_steps):
            target = _interpolate(previous, waypoint, min(1.0, (k + 1) / moving_steps))
            q = ik.step(q, target, dt)
        position_error, angle_error = _pose_errors(sapien_fk.link_pose(q), waypoint)
        assert position_error < POSITION_TOLERANCE_M, (robot_name, waypoint[:3, 3], position_error)
        assert angle_error < ORIENTATION_TOLERANCE_DEG, (robot_name, angle_error)
        previous = waypoint


def test_forward_kinematics_agrees_with_sapien(robot_name: str, sapien_fk) -> None:
    ik = ArmIK.for_robot(robot_name)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(np.maximum(ik.lower, -np.pi), np.minimum(ik.upper, np.pi))
        expected = sapien_fk.link_pose(q)
        actual = ik.forward(q)
        position_error, angle_error = _pose_errors(actual, expected)
        assert position_error < 1e-5 and angle_error < 1e-3


def test_respects_joint_and_velocity_limits_on_unreachable_target(robot_name: str) -> None:
    ik = ArmIK.for_robot(robot_name)
    dt = ik.spec.control_dt
    q = np.asarray(ik.spec.rest_arm_q, dtype=np.float64)
    start = ik.forward(q)
    # Two metres overhead and flipped: the arm stretches into its limits and cannot get there.
    unreachable = make_pose(_rotation((1.0, 0.0, 0.0), 180.0) @ start[:3, :3],
                            start[:3, 3] + (0.0, 0.0, 2.0))
    max_step = ik.velocity_limit * dt
    saturated_velocity = False
    for _ in range(200):
        q_next = ik.step(q, unreachable, dt)
        step = np.abs(q_next - q)
        assert np.all(step <= max_step + 1e-12)
        assert np.all(q_next >= ik.lower) and np.all(q_next <= ik.upper)
        saturated_velocity |= bool(np.any(step > 0.999 * max_step))
        q = q_next
    # The velocity limit must have been active, or this test proves nothing.
    assert saturated_velocity


def test_position_limit_stops_a_joint_pushed_against_it(robot_name: str) -> None:
    ik = ArmIK.for_robot(robot_name, IKConfig(posture_cost=0.0))
    q = np.asarray(ik.spec.rest_arm_q, dtype=np.float64)
    wrist_roll = ik.dof - 1
    # Keep asking for another 15 degrees about the tool axis: the wrist roll joint (whose axis
    # that is) spins until its upper limit and must stop there, never past it.
    for _ in range(300):
        target = ik.forward(q)
        target[:3, :3] = target[:3, :3] @ _rotation((0.0, 0.0, 1.0), 15.0)
        q = ik.step(q, target, ik.spec.control_dt)
        assert np.all(q >= ik.lower) and np.all(q <= ik.upper)
    assert q[wrist_roll] == pytest.approx(ik.upper[wrist_roll], abs=1e-3)


def test_jacobian_matches_finite_differences(robot_name: str) -> None:
    ik = ArmIK.for_robot(robot_name)
    q = np.asarray(ik.spec.rest_arm_q, dtype=np.float64) + 0.1
    jacobian = ik.jacobian(q)
    pose = ik.forward(q)
    h = 1e-6
    for i in range(ik.dof):
        dq = np.zeros(ik.dof)
        dq[i] = h
        perturbed = ik.forward(q + dq)
        linear = (perturbed[:3, 3] - pose[:3, 3]) / h
        angular = pin.log3(perturbed[:3, :3] @ pose[:3, :3].T) / h
        np.testing.assert_allclose(jacobian[:3, i], linear, atol=1e-5)
        np.testing.assert_allclose(jacobian[3:, i], angular, atol=1e-5)


def test_tracking_gain_slows_convergence() -> None:
    """alpha is eq. (1)'s tracking gain: a lower one closes less of the error per step."""
    errors = {}
    for gain in (1.0, 0.2):
        ik = ArmIK.for_robot("xarm7_ability", IKConfig(tracking_gain=gain))
        q = np.asarray(ik.spec.rest_arm_q, dtype=np.float64)
        start = ik.forward(q)
        target = make_pose(start[:3, :3], start[:3, 3] + (0.0, 0.0, 0.02))
        q = ik.step(q, target, ik.spec.control_dt)
        errors[gain] = np.linalg.norm(ik.forward(q)[:3, 3] - target[:3, 3])
    assert errors[1.0] < 0.2 * 0.02
    assert errors[0.2] > 0.7 * 0.02


def test_bad_input_raises_clear_errors() -> None:
    ik = ArmIK.for_robot("xarm7_ability")
    q = np.asarray(ik.spec.rest_arm_q, dtype=np.float64)
    target = ik.forward(q)
    with pytest.raises(InvalidJointsError, match="7 joints"):
        ik.step(q[:6], target, 0.05)
    with pytest.raises(InvalidJointsError, match="non-finite"):
        ik.step(np.full(7, np.nan), target, 0.05)
    with pytest.raises(InvalidJointsError, match="joint4"):
        ik.step(np.array([0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0]), target, 0.05)
    with pytest.raises(InvalidPoseError, match="4x4"):
        ik.step(q, target[:3], 0.05)
    scaled = target.copy()
    scaled[:3, :3] *= 2.0
    with pytest.raises(InvalidPoseError, match="orthonormal"):
        ik.step(q, scaled, 0.05)
    with pytest.raises(TeleopError, match="dt"):
        ik.step(q, target, 0.0)
    with pytest.raises(TeleopError, match="tracking_gain"):
        IKConfig(tracking_gain=0.0)


def test_slightly_out_of_limit_joints_are_clipped_not_rejected() -> None:
    ik = ArmIK.for_robot("panda")
    q = np.asarray(ik.spec.rest_arm_q, dtype=np.float64)
    elbow = ik.joint_names.index("panda_joint4")
    q[elbow] = ik.upper[elbow] + 0.01  # what PhysX can report at a limit
    q_next = ik.step(q, ik.forward(q), ik.spec.control_dt)
    assert q_next[elbow] <= ik.upper[elbow]


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["xarm7_ability", "panda"])
def test_drives_the_simulated_robot_onto_a_6dof_target(robot: str) -> None:
    """End to end through A's Workcell: IK commands go to the PD joint controllers and physics;
    the EE pose the simulator reports (SAPIEN link pose) settles on the target."""
    from sim.teleop.transforms import pose_from_position_quaternion
    from sim.workcell import Workcell

    ik = ArmIK.for_robot(robot)
    with Workcell("pick_place", robot) as workcell:
        obs = workcell.reset(seed=0)
        reported = pose_from_position_quaternion(obs.ee_pose[:3], obs.ee_pose[3:])
        start = ik.forward(obs.arm_q)
        assert _pose_errors(start, reported)[0] < 1e-5  # same model as the simulated robot
        target = make_pose(_rotation((0.3, -0.2, 1.0), 20.0) @ start[:3, :3],
                           start[:3, 3] + (0.05, -0.04, 0.05))
        hand = np.asarray(workcell.spec.rest_hand_q)
        command = obs.arm_q.copy()
        for _ in range(60):  # 3 s at 20 Hz
            command = ik.step(command, target, workcell.spec.control_dt)
            obs = workcell.step(np.concatenate([command, hand]))
        reached = pose_from_position_quaternion(obs.ee_pose[:3], obs.ee_pose[3:])
    position_error, angle_error = _pose_errors(reached, target)
    assert position_error < POSITION_TOLERANCE_M
    assert angle_error < ORIENTATION_TOLERANCE_DEG
