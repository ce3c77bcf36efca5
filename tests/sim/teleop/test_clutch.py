"""ClutchMapping: the seed's formula, the world-frame convention, indexing, clamp, scale,
alignment."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from sim.teleop.clutch import (
    OPENXR_TO_ROBOT,
    ClutchConfig,
    ClutchMapping,
    WorkspaceBox,
    operator_alignment,
)
from sim.teleop.errors import ClutchNotEngagedError, InvalidPoseError, TeleopError
from sim.teleop.transforms import invert_pose, make_pose

IDENTITY = ClutchConfig(alignment=np.eye(3))


def _rot(axis: tuple[float, float, float], degrees: float) -> np.ndarray:
    a = np.asarray(axis, dtype=np.float64)
    return pin.exp3(a / np.linalg.norm(a) * np.deg2rad(degrees))


def _pose(
    axis: tuple[float, float, float], degrees: float, position: tuple[float, ...]
) -> np.ndarray:
    return make_pose(_rot(axis, degrees), np.asarray(position, dtype=np.float64))


EE_0 = _pose((0.0, 1.0, 0.0), 180.0, (0.4, 0.0, 0.3))  # tool pointing down, as over a table


def test_equals_seed_formula_when_controller_starts_aligned_with_ee() -> None:
    controller_0 = make_pose(EE_0[:3, :3], (0.1, -0.2, 1.0))
    controller_t = _pose((1.0, 2.0, 0.5), 40.0, (0.15, -0.1, 1.05)) @ controller_0
    clutch = ClutchMapping(IDENTITY)
    clutch.engage(controller_0, EE_0)
    expected = EE_0 @ (invert_pose(controller_0) @ controller_t)
    np.testing.assert_allclose(clutch.target(controller_t), expected, atol=1e-12)


def test_translation_follows_world_displacement_whatever_the_orientations() -> None:
    controller_0 = _pose((0.0, 0.0, 1.0), 90.0, (0.0, 0.0, 1.0))  # not aligned with the EE
    clutch = ClutchMapping(IDENTITY)
    clutch.engage(controller_0, EE_0)
    moved = controller_0.copy()
    moved[:3, 3] += (0.1, 0.0, 0.0)
    target = clutch.target(moved)
    np.testing.assert_allclose(target[:3, 3], EE_0[:3, 3] + (0.1, 0.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(target[:3, :3], EE_0[:3, :3], atol=1e-12)
    # The literal body-frame reading would have moved the EE along its own x instead (here the
    # world -x, since the tool is flipped): the convention is observable, not cosmetic.
    literal = EE_0 @ invert_pose(controller_0) @ moved
    assert np.linalg.norm(literal[:3, 3] - target[:3, 3]) > 0.1


def test_rotation_is_about_the_world_axis_and_the_ee_origin() -> None:
    controller_0 = _pose((1.0, 0.0, 0.0), 30.0, (0.2, 0.1, 1.2))
    clutch = ClutchMapping(IDENTITY)
    clutch.engage(controller_0, EE_0)
    yawed = make_pose(_rot((0.0, 0.0, 1.0), 25.0) @ controller_0[:3, :3], controller_0[:3, 3])
    target = clutch.target(yawed)
    np.testing.assert_allclose(target[:3, 3], EE_0[:3, 3], atol=1e-12)  # turns in place
    np.testing.assert_allclose(
        target[:3, :3], _rot((0.0, 0.0, 1.0), 25.0) @ EE_0[:3, :3], atol=1e-12
    )


def test_release_freezes_and_reengage_indexes_from_the_current_ee() -> None:
    clutch = ClutchMapping(IDENTITY)
    controller = make_pose(np.eye(3), (0.0, 0.0, 1.0))
    clutch.engage(controller, EE_0)
    forward = controller.copy()
    forward[:3, 3] += (0.1, 0.0, 0.0)
    first = clutch.target(forward)
    clutch.release()
    assert not clutch.engaged
    # Hand goes back while released: the target must not move.
    np.testing.assert_allclose(clutch.target(controller), first)
    np.testing.assert_allclose(clutch.target(), first)
    # Re-engage from the back position with the EE where the first stroke left it.
    clutch.engage(controller, first)
    second = clutch.target(forward)
    np.testing.assert_allclose(second[:3, 3], EE_0[:3, 3] + (0.2, 0.0, 0.0), atol=1e-12)


def test_translation_scale_scales_translation_not_rotation() -> None:
    clutch = ClutchMapping(ClutchConfig(alignment=np.eye(3), translation_scale=0.5))
    controller_0 = make_pose(np.eye(3), (0.0, 0.0, 1.0))
    clutch.engage(controller_0, EE_0)
    controller_t = make_pose(_rot((1.0, 0.0, 0.0), 20.0), (0.1, -0.2, 1.3))
    target = clutch.target(controller_t)
    np.testing.assert_allclose(target[:3, 3], EE_0[:3, 3] + (0.05, -0.1, 0.15), atol=1e-12)
    np.testing.assert_allclose(target[:3, :3], _rot((1.0, 0.0, 0.0), 20.0) @ EE_0[:3, :3],
                               atol=1e-12)


def test_workspace_clamp_holds_at_the_wall_and_keeps_correspondence() -> None:
    box = WorkspaceBox(lower=(0.2, -0.3, 0.05), upper=(0.6, 0.3, 0.5))
    clutch = ClutchMapping(ClutchConfig(alignment=np.eye(3), workspace=box))
    controller_0 = make_pose(np.eye(3), (0.0, 0.0, 1.0))
    clutch.engage(controller_0, EE_0)
    down = controller_0.copy()
    down[:3, 3] += (0.0, 0.0, -0.5)  # 20 cm below the floor of the box
    np.testing.assert_allclose(clutch.target(down)[:3, 3], (0.4, 0.0, 0.05))
    back_a_bit = controller_0.copy()
    back_a_bit[:3, 3] += (0.0, 0.0, -0.3)  # still below the floor: EE stays at the wall
    np.testing.assert_allclose(clutch.target(back_a_bit)[:3, 3], (0.4, 0.0, 0.05))
    inside = controller_0.copy()
    inside[:3, 3] += (0.0, 0.0, -0.1)
    np.testing.assert_allclose(clutch.target(inside)[:3, 3], (0.4, 0.0, 0.2), atol=1e-12)


def test_openxr_alignment_maps_forward_up_right() -> None:
    clutch = ClutchMapping()  # default: OpenXR operator frame
    assert np.allclose(clutch.config.alignment, OPENXR_TO_ROBOT)
    controller_0 = make_pose(np.eye(3), (0.0, 1.2, 0.0))
    cases = {  # OpenXR displacement -> robot displacement
        (0.0, 0.0, -0.1): (0.1, 0.0, 0.0),  # forward
        (0.0, 0.1, 0.0): (0.0, 0.0, 0.1),  # up
        (0.1, 0.0, 0.0): (0.0, -0.1, 0.0),  # right
    }
    for xr_move, robot_move in cases.items():
        clutch.engage(controller_0, EE_0)
        moved = controller_0.copy()
        moved[:3, 3] += xr_move
        np.testing.assert_allclose(clutch.target(moved)[:3, 3] - EE_0[:3, 3], robot_move,
                                   atol=1e-12)
    # A yaw of the hand about OpenXR's up axis is a yaw about the robot's z.
    clutch.engage(controller_0, EE_0)
    turned = make_pose(_rot((0.0, 1.0, 0.0), 30.0), controller_0[:3, 3])
    np.testing.assert_allclose(
        clutch.target(turned)[:3, :3], _rot((0.0, 0.0, 1.0), 30.0) @ EE_0[:3, :3], atol=1e-12
    )


def test_operator_facing_the_robot_mirrors_motion() -> None:
    alignment = operator_alignment(operator_yaw_deg=180.0)
    np.testing.assert_allclose(alignment @ (0.0, 0.0, -1.0), (-1.0, 0.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(alignment @ (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), atol=1e-12)


def test_errors() -> None:
    clutch = ClutchMapping()
    with pytest.raises(ClutchNotEngagedError):
        clutch.target(np.eye(4))
    with pytest.raises(InvalidPoseError):
        clutch.engage(np.eye(3), EE_0)
    clutch.engage(np.eye(4), EE_0)
    with pytest.raises(InvalidPoseError):
        clutch.target()
    with pytest.raises(InvalidPoseError):
        clutch.target(np.full((4, 4), np.nan))
    with pytest.raises(TeleopError):
        ClutchConfig(translation_scale=0.0)
    with pytest.raises(InvalidPoseError):
        ClutchConfig(alignment=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(TeleopError):
        WorkspaceBox(lower=(0.0, 0.0, 0.0), upper=(1.0, -1.0, 1.0))
