import numpy as np
import torch

from policies.grasp.checkpoint import load_grasp_models, save_grasp_model
from policies.grasp.cvae import GraspCVAE
from policies.grasp.dataset import GraspDataset
from policies.grasp.hand_pose import pose_dim
from policies.grasp.scorer import GraspScorer, clouds_in_palm_frames
from policies.grasp.training import GraspScorerTrainConfig, train_grasp_scorer


def _random_pose(rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    pose = np.eye(4)
    pose[:3, :3] = q
    pose[:3, 3] = rng.normal(size=3)
    return pose


def test_palm_frame_clouds_match_the_inverse_transform() -> None:
    rng = np.random.default_rng(0)
    cloud = rng.normal(size=(20, 3))
    wrists = np.stack([_random_pose(rng) for _ in range(3)])
    local = clouds_in_palm_frames(cloud, wrists)
    for k, wrist in enumerate(wrists):
        homogeneous = np.c_[cloud, np.ones(len(cloud))]
        expected = (np.linalg.inv(wrist) @ homogeneous.T).T[:, :3]
        assert np.allclose(local[k], expected, atol=1e-12)


def _synthetic_tests(n: int, seed: int) -> GraspDataset:
    """Lift tests where a grasp lifts iff the object centre sits less than 5 cm in front of the
    palm (palm-frame y): a rule about where the object is relative to the hand."""
    rng = np.random.default_rng(seed)
    ideal = np.array([0.0, 0.05, 0.1])  # palm frame
    centres = rng.uniform([0.35, -0.1, 0.02], [0.5, 0.1, 0.04], (n, 3))
    points = centres[:, None, :] + rng.normal(0.0, 0.01, (n, 128, 3))
    wrists = np.tile(np.eye(4), (n, 1, 1))
    wrists[:, :3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    offsets = rng.uniform(-0.03, 0.03, (n, 3))
    wrists[:, :3, 3] = centres - np.einsum("ij,nj->ni", wrists[0, :3, :3], ideal + offsets)
    lifted = offsets[:, 1] < 0.0
    fingers = np.tile([-1.8, 1.0, 1.0, 1.0, 1.0, 0.4], (n, 1))
    ids = np.array([f"obj_{i % 10}" for i in range(n)])
    return GraspDataset(points.astype(np.float32), wrists, fingers, ids, {}, lifted)


def test_scorer_learns_which_tests_lifted_and_measures_itself_on_unseen_objects() -> None:
    dataset = _synthetic_tests(600, 1)
    assert 0.3 < dataset.lifted.mean() < 0.7
    config = GraspScorerTrainConfig(epochs=25, n_points=32, validation_fraction=0.2)
    scorer, report = train_grasp_scorer(dataset, config)
    assert report.n_tests == 600 and len(report.validation_objects) == 2
    assert report.validation_auc is not None and report.validation_auc > 0.85
    fresh = _synthetic_tests(200, 2)
    p = np.concatenate([
        scorer.probability(c, w[None], f[None])
        for c, w, f in zip(fresh.points, fresh.wrists, fresh.fingers, strict=True)
    ])
    assert ((p >= 0.5) == fresh.lifted).mean() > 0.8


def test_checkpoint_keeps_the_scorer_and_reads_files_without_one(tmp_path) -> None:
    cvae = GraspCVAE(pose_dim(6), point_widths=(8,), hidden=(8,))
    scorer = GraspScorer(pose_dim(6), n_points=16, point_widths=(8,), hidden=(8,))
    torch.nn.init.normal_(scorer.head[-1].weight)
    rng = np.random.default_rng(3)
    cloud = rng.normal(size=(40, 3))
    wrists, fingers = np.stack([_random_pose(rng)]), np.zeros((1, 6))
    save_grasp_model(tmp_path / "with.pt", cvae, {}, scorer)
    _, loaded, _ = load_grasp_models(tmp_path / "with.pt")
    assert loaded is not None
    assert np.allclose(loaded.probability(cloud, wrists, fingers),
                       scorer.probability(cloud, wrists, fingers))
    save_grasp_model(tmp_path / "without.pt", cvae, {})
    model, none, _ = load_grasp_models(tmp_path / "without.pt")
    assert none is None and model.pose_dim == pose_dim(6)
