import numpy as np
import pytest
import torch
from torch import nn

from policies.layers import MIN_STD, fit_standardisation, mlp


def test_mlp_has_relu_between_layers_and_none_after_the_last() -> None:
    net = mlp([3, 8, 5, 2])
    kinds = [type(layer) for layer in net]
    assert kinds == [nn.Linear, nn.ReLU, nn.Linear, nn.ReLU, nn.Linear]
    shapes = [(net[i].in_features, net[i].out_features) for i in (0, 2, 4)]
    assert shapes == [(3, 8), (8, 5), (5, 2)]
    # Without a final ReLU the output can be negative (a logit, a normalised pose).
    torch.nn.init.constant_(net[4].bias, -1.0)
    torch.nn.init.zeros_(net[4].weight)
    assert (net(torch.randn(4, 3)) == -1.0).all()


@pytest.mark.parametrize("sizes", [[4], [], [3, 0, 2]])
def test_mlp_rejects_sizes_that_make_no_network(sizes: list[int]) -> None:
    with pytest.raises(ValueError, match="MLP"):
        mlp(sizes)


def test_standardisation_copies_column_statistics_and_floors_constant_columns() -> None:
    rng = np.random.default_rng(0)
    samples = np.c_[rng.normal(2.0, 3.0, 500), np.full(500, 7.0)]
    mean, std = torch.zeros(2), torch.ones(2)
    fit_standardisation(mean, std, samples)
    assert np.allclose(mean.numpy(), samples.mean(axis=0), atol=1e-6)
    assert np.isclose(std[0].item(), samples[:, 0].std(), rtol=1e-6)
    assert std[1].item() == pytest.approx(MIN_STD)


def test_standardisation_rejects_samples_of_another_width() -> None:
    with pytest.raises(ValueError, match="shape"):
        fit_standardisation(torch.zeros(3), torch.ones(3), np.zeros((10, 2)))
