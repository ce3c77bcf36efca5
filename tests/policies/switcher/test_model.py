from pathlib import Path

import numpy as np
import torch

from policies.switcher.checkpoint import load_switcher, save_switcher
from policies.switcher.model import SwitcherNet


def test_switch_logit_ignores_point_order() -> None:
    torch.manual_seed(0)
    net = SwitcherNet("default", 13, point_widths=(16, 32), head_widths=(32,))
    points, state = torch.randn(4, 64, 3), torch.randn(4, 13)
    assert torch.allclose(net(points, state), net(points[:, torch.randperm(64)], state), atol=1e-6)


def test_normalisation_travels_with_the_checkpoint(tmp_path: Path) -> None:
    net = SwitcherNet("default", 13, point_widths=(16,), head_widths=(8,))
    rng = np.random.default_rng(0)
    net.fit_normalization(rng.normal(0.5, 0.1, (10, 20, 3)), rng.normal(1.0, 2.0, (10, 13)))
    version = save_switcher(tmp_path / "s.pt", net, {"note": "test"})
    loaded, checkpoint = load_switcher(tmp_path / "s.pt")
    assert checkpoint.version == version and checkpoint.metadata == {"note": "test"}
    assert torch.allclose(loaded.vector_mean, net.vector_mean)
    assert torch.allclose(loaded.point_scale, net.point_scale)
    x = torch.randn(2, 20, 3), torch.randn(2, 13)
    assert torch.allclose(loaded(*x), net.eval()(*x))
