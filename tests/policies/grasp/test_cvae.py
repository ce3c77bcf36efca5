import numpy as np
import torch

from policies.grasp.cvae import GraspCVAE
from policies.grasp.dataset import GraspDataset
from policies.grasp.training import GraspTrainConfig, train_grasp_cvae


def _tiny_dataset(n: int = 96) -> GraspDataset:
    # Boxes of random height; the grasp hovers at the box's top: pose depends on the cloud.
    rng = np.random.default_rng(0)
    heights = rng.uniform(0.03, 0.1, n)
    points = rng.uniform(-0.02, 0.02, (n, 64, 3))
    points[:, :, 2] = rng.uniform(0, 1, (n, 64)) * heights[:, None]
    points += np.array([0.45, 0.0, 0.0])
    wrists = np.tile(np.eye(4), (n, 1, 1))
    wrists[:, :3, 3] = np.c_[np.full(n, 0.45), rng.normal(0, 0.01, n), heights + 0.02]
    fingers = np.c_[np.full(n, -1.5), np.tile(heights[:, None] * 10, (1, 4)), np.full(n, 1.0)]
    return GraspDataset(points.astype(np.float32), wrists, fingers, np.array(["box"] * n))


def test_reconstruction_plus_kl_falls_on_a_tiny_set() -> None:
    config = GraspTrainConfig(epochs=30, batch_size=32, latent_dim=4, point_widths=(16, 32),
                              hidden=(64, 64))
    _, report = train_grasp_cvae(_tiny_dataset(), config)
    assert len(report.epoch_losses) == 30 and report.n_grasps == 96 and report.n_objects == 1
    assert report.epoch_losses[-1] < 0.5 * report.epoch_losses[0]
    assert report.epoch_reconstruction[-1] < 0.5 * report.epoch_reconstruction[0]
    assert report.epoch_kl[-1] > 0.0


def test_samples_have_the_pose_shape_and_depend_on_the_latent() -> None:
    model = GraspCVAE(15, latent_dim=4, point_widths=(16,), hidden=(32,))
    cloud = torch.randn(64, 3) * 0.02
    samples = model.sample(cloud, 16, torch.Generator().manual_seed(0))
    assert samples.shape == (16, 15)
    assert not torch.allclose(samples[0], samples[1])
