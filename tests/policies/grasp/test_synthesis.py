import numpy as np

from policies.grasp.hand_geometry import PALM_SURFACE_Y
from policies.grasp.hand_pose import HandPose
from policies.grasp.operator_pregrasp import operator_pregrasp
from policies.grasp.synthesis import GraspSampleSpace, perturb_grasp, sample_grasp


def _cube(centre: np.ndarray, half: float = 0.02) -> np.ndarray:
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
    return corners + centre


def test_samples_put_the_object_where_the_parameters_say() -> None:
    centre = np.array([0.45, 0.05, 0.02])
    pose = np.eye(4)
    pose[:3, 3] = centre
    space = GraspSampleSpace(gap=(0.004, 0.004), past_thumb=(0.08, 0.08), across=(-0.01, -0.01),
                             normal_tilt=(0.0, 0.0), min_fingertip_height=-1.0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        grasp = sample_grasp(rng, pose, _cube(centre), space)
        r = grasp.wrist[:3, :3]
        assert np.allclose(r.T @ r, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(r), 1.0)
        local = r.T @ (centre - grasp.wrist[:3, 3])
        # Palm face `gap` from the cube's face towards the palm, which is 2 cm from its centre
        # for a palm normal that is horizontal (any heading: the half-diagonal is larger).
        low = PALM_SURFACE_Y + 0.02 + 0.004 - 1e-9
        high = PALM_SURFACE_Y + 0.02 * np.sqrt(2) + 0.004 + 1e-9
        assert low <= local[1] <= high
        assert np.isclose(local[0], -0.01)
        assert abs(grasp.palm_normal[2]) < 1e-9  # horizontal palm normal (tilt 0)
        assert grasp.palm_normal @ np.r_[centre[:2], 0.0] > 0  # facing away from the robot


def test_open_fingertips_are_lifted_off_the_table() -> None:
    centre = np.array([0.45, 0.0, 0.015])
    pose = np.eye(4)
    pose[:3, 3] = centre
    rng = np.random.default_rng(1)
    space = GraspSampleSpace(finger_tilt=(0.6, 0.6))
    for _ in range(10):
        grasp = sample_grasp(rng, pose, _cube(centre, 0.015), space)
        tips = [grasp.wrist[:3, :3] @ t + grasp.wrist[:3, 3]
                for t in ([-0.03, 0, 0.173], [0.034, 0, 0.168])]
        assert min(t[2] for t in tips) >= space.min_fingertip_height - 1e-9


def test_perturbations_stay_near_and_within_limits() -> None:
    wrist = np.eye(4)
    wrist[:3, 3] = [0.4, 0.0, 0.1]
    grasp = HandPose(wrist, np.array([-2.09, 2.0, 1.0, 1.0, 1.0, 0.5]))
    rng = np.random.default_rng(2)
    lower, upper = np.array([-2.0943951] + [0.0] * 5), np.array([0.0] + [2.0943951] * 5)
    for _ in range(20):
        near = perturb_grasp(rng, grasp, finger_limits=(lower, upper))
        assert np.linalg.norm(near.wrist[:3, 3] - wrist[:3, 3]) < 0.03
        assert np.all(near.fingers >= lower) and np.all(near.fingers <= upper)


def test_operator_pregrasps_face_the_object_from_the_robot_side() -> None:
    points = np.random.default_rng(3).normal([0.45, 0.1, 0.03], 0.01, (128, 3))
    for seed in range(10):
        pose = operator_pregrasp(points, np.random.default_rng(seed))
        to_object = points.mean(axis=0) - pose[:3, 3]
        assert pose[:3, 1] @ to_object > 0.05  # the palm faces the object, several cm away
        assert pose[2, 3] >= 0.03


def test_top_grasps_put_the_palm_over_the_object_and_the_fingers_across_its_narrow_side() -> None:
    from policies.grasp.synthesis import TopGraspSampleSpace, sample_top_grasp

    centre = np.array([0.45, 0.05, 0.02])
    pose = np.eye(4)
    pose[:3, 3] = centre
    # A bar long along y: its narrow side is along x, so the fingers should head along +-x.
    corners = [[x, y, z] for x in (-0.015, 0.015) for y in (-0.04, 0.04) for z in (-0.02, 0.02)]
    bar = np.array(corners) + centre
    space = TopGraspSampleSpace(heading_jitter=0.0, radial_share=0.0, pitch=(0.3, 0.3),
                                gap=(0.004, 0.004), along=(0.1, 0.1), across=(-0.01, -0.01))
    rng = np.random.default_rng(4)
    for _ in range(10):
        grasp = sample_top_grasp(rng, pose, bar, space)
        r = grasp.wrist[:3, :3]
        assert np.allclose(r.T @ r, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(r), 1.0)
        fingers = r[:, 2]
        assert np.isclose(np.arcsin(-fingers[2]), 0.3)  # pitched 0.3 rad down
        assert abs(fingers[1]) < 1e-9 and fingers[0] > 0  # along +x: the minor axis nearest radial
        assert grasp.palm_normal[2] < -0.9  # palm facing down
        local = r.T @ (centre - grasp.wrist[:3, 3])
        assert np.allclose(local[[0, 2]], [-0.01, 0.1])
        # The palm face 4 mm beyond the bar's furthest corner along the palm normal.
        reach = np.max((centre - bar) @ grasp.palm_normal)
        assert np.isclose(local[1], PALM_SURFACE_Y + reach + 0.004)


def test_the_operator_from_above_hovers_the_palm_down_over_the_top() -> None:
    from policies.grasp.operator_pregrasp import OperatorPregraspModel

    points = np.random.default_rng(5).normal([0.45, 0.1, 0.03], 0.01, (128, 3))
    model = OperatorPregraspModel(style="above")
    for seed in range(10):
        pose = operator_pregrasp(points, np.random.default_rng(seed), model)
        assert pose[2, 1] < -0.9  # palm normal points down
        gap = pose[2, 3] - PALM_SURFACE_Y - points[:, 2].max()
        assert 0.05 - 1e-9 <= gap <= 0.07 + 1e-9
