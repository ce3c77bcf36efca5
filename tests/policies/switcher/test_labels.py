import numpy as np
import pytest

from policies.errors import PolicyInputError
from policies.switcher.labels import soft_label, soft_switch_labels


@pytest.mark.parametrize(
    ("offset", "expected"),
    [(0, 1.0), (5, 0.75), (-5, 0.75), (10, 0.5), (-10, 0.5), (13, 0.4), (-13, 0.4),
     (17.5, 0.25), (25, 0.0), (-25, 0.0), (26, 0.0), (-40, 0.0)],
)
def test_label_at_exact_offsets(offset: float, expected: float) -> None:
    assert float(soft_label(offset)) == pytest.approx(expected, abs=1e-12)


def test_episode_labels_are_centred_on_the_switch_frame() -> None:
    labels = soft_switch_labels(60, 30)
    assert labels.dtype == np.float32 and labels.shape == (60,)
    assert labels[30] == 1.0 and labels[20] == labels[40] == 0.5
    assert labels[5] == labels[55] == 0.0
    assert np.all(np.diff(labels[:31]) >= 0) and np.all(np.diff(labels[30:]) <= 0)


def test_switch_frame_outside_the_episode_is_refused() -> None:
    with pytest.raises(PolicyInputError):
        soft_switch_labels(10, 10)
