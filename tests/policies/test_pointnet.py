import torch

from policies.pointnet import PointNetEncoder


def test_feature_does_not_depend_on_point_order() -> None:
    torch.manual_seed(0)
    encoder = PointNetEncoder((16, 32))
    points = torch.randn(3, 50, 3)
    shuffled = points[:, torch.randperm(50)]
    assert torch.allclose(encoder(points), encoder(shuffled), atol=1e-6)


def test_feature_depends_on_the_points() -> None:
    torch.manual_seed(0)
    encoder = PointNetEncoder((16, 32))
    points = torch.randn(1, 50, 3)
    moved = points.clone()
    moved[0, 0] += 5.0  # one far point changes the max
    assert not torch.allclose(encoder(points), encoder(moved))
    assert encoder(points).shape == (1, 32)


def test_rejects_a_wrong_shape() -> None:
    import pytest

    with pytest.raises(ValueError, match="shape"):
        PointNetEncoder((8,))(torch.zeros(4, 3))
