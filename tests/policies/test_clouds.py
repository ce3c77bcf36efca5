import numpy as np
import pytest

from policies.clouds import fixed_size_cloud
from policies.errors import PolicyInputError


def test_resamples_only_visible_finite_points() -> None:
    points = np.array([[0, 0, 0], [1, 1, 1], [np.nan, 0, 0], [5, 5, 5]], dtype=float)
    mask = np.array([True, True, True, False])
    cloud = fixed_size_cloud(points, 64, mask, np.random.default_rng(0))
    assert cloud.shape == (64, 3) and cloud.dtype == np.float32
    assert {tuple(p) for p in cloud} <= {(0.0, 0.0, 0.0), (1.0, 1.0, 1.0)}


def test_no_visible_point_is_an_error() -> None:
    with pytest.raises(PolicyInputError, match="no visible"):
        fixed_size_cloud(np.zeros((3, 3)), 8, np.zeros(3, dtype=bool))
    with pytest.raises(PolicyInputError, match="mask"):
        fixed_size_cloud(np.zeros((3, 3)), 8, np.zeros(2, dtype=bool))
