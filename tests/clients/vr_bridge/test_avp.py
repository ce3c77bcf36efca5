"""avp_stream frames -> protocol hands, checked against explicit matrix inverses."""

from __future__ import annotations

import numpy as np
import pytest

from clients.vr_bridge.avp import PinchClutch, avp_hand, pinch_strength
from clients.vr_bridge.errors import InvalidHandData
from clients.vr_bridge.sender import hand_message
from protocol import IntentKind
from protocol.hand_layouts import LAYOUTS
from protocol.rotations import quaternion_to_matrix
from tests.clients.vr_bridge.synthetic import avp_frame, rigid, visionos_fingers


@pytest.mark.parametrize("n_joints", [25, 27])
def test_hand_comes_out_in_the_y_up_frame_with_wrist_frame_keypoints(n_joints: int) -> None:
    rng = np.random.default_rng(11)
    anchor = rigid(rng.normal(size=3), np.array([0.1, 1.1, -0.4]))  # visionOS world, y up
    fingers = visionos_fingers(0.3, rng, n_joints)
    sample = avp_hand(avp_frame(anchor, fingers, pinch_m=0.02))
    wrist_joint = anchor @ fingers[0]
    np.testing.assert_allclose(sample.wrist_position, wrist_joint[:3, 3], atol=1e-9)
    np.testing.assert_allclose(quaternion_to_matrix(np.asarray(sample.wrist_quaternion)),
                               wrist_joint[:3, :3], atol=1e-9)
    # Oracle: each picked joint's position in the wrist joint's frame, by a 4x4 inverse.
    expected = [(np.linalg.inv(fingers[0]) @ fingers[j])[:3, 3]
                for j in LAYOUTS["visionos"].indices]
    np.testing.assert_allclose(sample.keypoints, expected, atol=1e-9)
    assert sample.pinch == 1.0 and sample.handedness == "right"
    message = hand_message(sample, seq=1, t=0.0)  # the protocol accepts it as is
    assert len(message.keypoints) == 21 and message.wrist.p[1] == pytest.approx(
        wrist_joint[1, 3])


def test_moving_the_hand_forward_is_minus_z_on_the_wire() -> None:
    rng = np.random.default_rng(2)
    fingers = visionos_fingers(0.0, rng)
    anchor = rigid(np.zeros(3), np.array([0.0, 1.0, -0.3]))
    ahead = anchor.copy()
    ahead[2, 3] -= 0.1  # 10 cm further from the operator in visionOS's frame (-z forward)
    before, after = avp_hand(avp_frame(anchor, fingers)), avp_hand(avp_frame(ahead, fingers))
    delta = np.subtract(after.wrist_position, before.wrist_position)
    np.testing.assert_allclose(delta, [0.0, 0.0, -0.1], atol=1e-9)
    np.testing.assert_allclose(after.keypoints, before.keypoints, atol=1e-12)


def test_bad_frames_are_refused_clearly() -> None:
    rng = np.random.default_rng(0)
    frame = avp_frame(np.eye(4), visionos_fingers(0.0, rng))
    with pytest.raises(InvalidHandData, match="right_fingers"):
        avp_hand({**frame, "right_fingers": np.zeros((24, 4, 4))})
    with pytest.raises(InvalidHandData, match="right_wrist"):
        avp_hand({**frame, "right_wrist": np.zeros((3, 3))})
    nan_wrist = frame["right_wrist"].copy()  # type: ignore[union-attr]
    nan_wrist[0, 0, 3] = np.nan
    with pytest.raises(InvalidHandData, match="non-finite"):
        avp_hand({**frame, "right_wrist": nan_wrist})
    squashed = visionos_fingers(0.0, rng)
    squashed[0, :3, :3] *= 2.0
    with pytest.raises(InvalidHandData, match="rigid"):
        avp_hand({**frame, "right_fingers": squashed})


def test_left_hand_and_pinch_strength() -> None:
    rng = np.random.default_rng(4)
    sample = avp_hand(avp_frame(np.eye(4), visionos_fingers(0.0, rng), left_pinch_m=0.055),
                      "left")
    assert sample.handedness == "left" and sample.pinch == pytest.approx(0.5)
    assert pinch_strength(0.2) == 0.0 and pinch_strength(0.0) == 1.0


def test_pinch_clutch_has_hysteresis() -> None:
    clutch = PinchClutch(engage_m=0.02, release_m=0.04)
    assert clutch.update(0.05) is None
    assert clutch.update(0.015) == IntentKind.CLUTCH_ENGAGE
    assert clutch.update(0.03) is None  # between the thresholds: stays engaged
    assert clutch.update(0.019) is None
    assert clutch.update(0.045) == IntentKind.CLUTCH_RELEASE
    assert clutch.update(None) is None and not clutch.engaged


def test_avp_source_without_the_package_says_how_to_get_it(capsys: pytest.CaptureFixture[str]
                                                           ) -> None:
    import importlib.util

    from clients.vr_bridge.cli import main

    if importlib.util.find_spec("avp_stream") is not None:
        pytest.skip("avp-stream is installed here")
    assert main(["avp", "--ip", "127.0.0.1", "--server", "http://127.0.0.1:9"]) == 1
    assert "avp-stream is not installed" in capsys.readouterr().err
