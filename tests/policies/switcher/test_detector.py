import numpy as np
import pytest
import torch

from policies.errors import PolicyInputError
from policies.switcher.detector import SwitchDetector
from policies.switcher.model import SwitcherNet


def _detector_with_logit_equal_to_joint0() -> SwitchDetector:
    # mean_point variant, no hidden layer: logit = w . [centroid, q] + b with w picking q[0].
    net = SwitcherNet("mean_point", 3 + 13, head_widths=())
    with torch.no_grad():
        net.head[0].weight.zero_()
        net.head[0].weight[0, 3] = 1.0
        net.head[0].bias.zero_()
    return SwitchDetector(net, "test-version", threshold=0.9, n_points=16)


def _frame(q0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = np.zeros(13)
    q[0] = q0
    return np.random.default_rng(0).normal(0.4, 0.01, (40, 3)), q, np.r_[0.3, 0, 0.3, 1, 0, 0, 0]


def test_fires_once_at_the_first_probability_above_threshold() -> None:
    detector = _detector_with_logit_equal_to_joint0()
    # sigmoid: 0.12, 0.5, 0.881 (below 0.9), 0.909 (first above), 0.95, 0.73, 0.98
    decisions = [detector.step(*_frame(q0)) for q0 in (-2.0, 0.0, 2.0, 2.3, 3.0, 1.0, 4.0)]
    assert [d.fire for d in decisions] == [False, False, False, True, False, False, False]
    assert [d.switched for d in decisions] == [False, False, False, True, True, True, True]
    assert decisions[2].probability == pytest.approx(1 / (1 + np.exp(-2.0)), abs=1e-5)
    assert detector.fired_at == 3 and detector.version == "test-version"
    detector.reset()
    assert detector.fired_at is None and not detector.step(*_frame(0.0)).switched


def test_an_invisible_object_never_switches() -> None:
    detector = _detector_with_logit_equal_to_joint0()
    points, q, pose = _frame(5.0)
    decision = detector.step(points, q, pose, mask=np.zeros(len(points), dtype=bool))
    assert decision.probability == 0.0 and not decision.fire
    with pytest.raises(PolicyInputError):
        detector.step(np.zeros((4, 2)), q, pose)
