"""TriggerMapping: monotone, right endpoints, and a power grasp that is one (checked by FK)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from sim.assets import maniskill_robot_asset
from sim.robots.specs import ABILITY_Q2_MULTIPLIER, ABILITY_Q2_OFFSET
from sim.teleop.errors import TeleopError
from sim.teleop.trigger import JointRamp, TriggerMapping

TRIGGERS = np.linspace(0.0, 1.0, 41)


def _ability_tips(mapping: TriggerMapping, hand_q: np.ndarray) -> dict[str, np.ndarray]:
    """Fingertip positions in the standalone hand's base_link (x = out of the palm)."""
    urdf = maniskill_robot_asset("ability_hand", "ability_hand_right.urdf")
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    q = pin.neutral(model)
    for name, value in zip(mapping.joint_names, hand_q, strict=True):
        q[model.joints[model.getJointId(name)].idx_q] = value
        if name.endswith("_q1") and not name.startswith("thumb"):
            coupled = model.joints[model.getJointId(name.replace("_q1", "_q2"))].idx_q
            q[coupled] = ABILITY_Q2_MULTIPLIER * value + ABILITY_Q2_OFFSET
    pin.framesForwardKinematics(model, data, q)
    return {f: data.oMf[model.getFrameId(f"{f}_tip")].translation.copy()
            for f in ("thumb", "index", "middle", "ring", "pinky")}


@pytest.mark.parametrize("robot", ["xarm7_ability", "panda"])
def test_every_joint_moves_monotonically_from_open_to_closed(robot: str) -> None:
    mapping = TriggerMapping.for_robot(robot)
    postures = np.array([mapping.hand_q(t) for t in TRIGGERS])
    direction = np.sign(postures[-1] - postures[0])
    assert np.all(direction != 0)  # every joint takes part
    assert np.all(np.diff(postures, axis=0) * direction >= -1e-12)
    assert np.all(postures >= np.asarray(mapping.spec.hand_lower) - 1e-9)
    assert np.all(postures <= np.asarray(mapping.spec.hand_upper) + 1e-9)


def test_panda_trigger_closes_the_gripper() -> None:
    mapping = TriggerMapping.for_robot("panda")
    assert mapping.hand_q(0.0) == pytest.approx([0.04])
    assert mapping.hand_q(1.0) == pytest.approx([0.0])
    assert mapping.hand_q(0.5) == pytest.approx([0.02])


def test_ability_trigger_gives_an_opposed_power_grasp() -> None:
    mapping = TriggerMapping.for_robot("xarm7_ability")
    np.testing.assert_allclose(mapping.hand_q(0.0), 0.0)
    open_tips = _ability_tips(mapping, mapping.hand_q(0.0))
    closed_tips = _ability_tips(mapping, mapping.hand_q(1.0))
    for finger in ("index", "middle", "ring", "pinky"):
        # Fingers curl in: tips come well down towards the palm and in front of it.
        assert closed_tips[finger][2] < open_tips[finger][2] - 0.08
        assert closed_tips[finger][0] > 0.01
    # Opposition: the thumb tip leaves the palm's side and ends in front of the palm, opposite
    # the curled fingers (between the index and ring fingers, across the palm).
    assert open_tips["thumb"][1] > 0.1
    assert closed_tips["thumb"][0] > 0.04
    assert closed_tips["ring"][1] < closed_tips["thumb"][1] < closed_tips["index"][1]


def test_thumb_clears_the_index_finger_along_the_whole_travel() -> None:
    mapping = TriggerMapping.for_robot("xarm7_ability")
    gaps = []
    for t in TRIGGERS:
        tips = _ability_tips(mapping, mapping.hand_q(t))
        gaps.append(np.linalg.norm(tips["thumb"] - tips["index"]))
    assert min(gaps) > 0.02


def test_out_of_range_triggers() -> None:
    mapping = TriggerMapping.for_robot("panda")
    assert mapping.hand_q(1.02) == pytest.approx([0.0])  # calibration drift is clamped
    with pytest.raises(TeleopError):
        mapping.hand_q(1.5)
    with pytest.raises(TeleopError):
        mapping.hand_q(float("nan"))
    with pytest.raises(TeleopError):
        JointRamp("thumb_q1", 0.0, -1.0, start=0.6, end=0.4)
