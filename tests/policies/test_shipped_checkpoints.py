"""The shipped checkpoints give the outputs they gave when they were trained.

`REFERENCE` was recorded by running `shipped_outputs()` with the code the checkpoints were
trained with (the switchers: commit e75e769, trained on 400 `assist-manual` recordings read back
from a server's storage; the grasp policy: its retrain on the lift-test plan's 49 objects), so a
refactor of the model classes that renames a parameter, reorders a layer or changes a
normalisation shows up here as a load error or a changed number. Inputs are built from
arithmetic (no random generator whose stream could change between numpy versions).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from policies.checkpoints import CHECKPOINT_DIR
from policies.grasp.checkpoint import load_grasp_models
from policies.switcher.checkpoint import load_switcher

SWITCHER_FILES = ("switcher", "switcher_camera_frame", "switcher_ee_pose", "switcher_mean_point")
# Roughly where each variant's clouds sit (base frame; camera frame for camera_frame).
_CLOUD_CENTRES = {"camera_frame": (0.0, 0.015, 0.7)}
_BASE_CENTRE = (0.48, 0.0, 0.04)


def _pattern(rows: int, cols: int, phase: float) -> np.ndarray:
    """A fixed, irregular (rows, cols) array in [-1, 1]."""
    index = np.arange(rows * cols, dtype=np.float64).reshape(rows, cols)
    return np.sin(0.37 * index * index + phase) * np.cos(1.3 * index + 2.0 * phase)


def _palm_down(angle: float, offset: np.ndarray) -> np.ndarray:
    """4x4 palm pose above the object: fingers (+z) pointing down, turned `angle` about z."""
    c, s = np.cos(angle), np.sin(angle)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    pose = np.eye(4)
    pose[:3, :3] = turn @ np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    pose[:3, 3] = offset
    return pose


def _grasp_outputs() -> dict[str, list[float]]:
    cvae, scorer, _ = load_grasp_models(CHECKPOINT_DIR / "grasp.pt")
    assert scorer is not None
    cloud = np.asarray(_BASE_CENTRE) + 0.03 * _pattern(100, 3, 0.0)
    centred = torch.from_numpy((cloud - cloud.mean(axis=0)).astype(np.float32))
    samples = cvae.sample(centred, 2, torch.Generator().manual_seed(0))
    with torch.inference_mode():
        feature = cvae.cloud_feature(centred[None])
        offset = 0.5 * _pattern(1, cvae.pose_dim, 1.0).astype(np.float32)
        pose = torch.from_numpy(cvae.pose_mean.numpy() + offset)
        mu, logvar = cvae.encode(pose, feature)
        wrists = np.stack([
            _palm_down(a, cloud.mean(axis=0) + np.array([0.0, 0.0, 0.08 + 0.01 * i]))
            for i, a in enumerate((0.0, 0.8, 2.0))
        ])
        fingers = np.tile([-1.8, 1.0, 1.0, 1.0, 1.0, 0.4], (3, 1)) + 0.2 * _pattern(3, 6, 2.0)
        logits = scorer(*scorer.inputs(cloud, wrists, fingers))
    return {
        "cvae.sample": samples.flatten().tolist(),
        "cvae.encode": torch.cat([mu, logvar], dim=-1).flatten().tolist(),
        "scorer.logits": logits.flatten().tolist(),
    }


def _switcher_outputs(name: str) -> list[float]:
    net, _ = load_switcher(CHECKPOINT_DIR / f"{name}.pt")
    centre = np.asarray(_CLOUD_CENTRES.get(net.variant, _BASE_CENTRE))
    points = centre + 0.03 * _pattern(3 * net.n_points, 3, 3.0).reshape(3, net.n_points, 3)
    # Joint/pose vectors within the spread of the training data (the net's own statistics).
    vectors = net.vector_mean.numpy() + net.vector_std.numpy() * _pattern(3, net.vector_dim, 4.0)
    with torch.inference_mode():
        logits = net(torch.from_numpy(points.astype(np.float32)),
                     torch.from_numpy(vectors.astype(np.float32)))
    return logits.flatten().tolist()


def _outputs(name: str) -> dict[str, list[float]]:
    """The outputs of shipped file `name` (without ``.pt``) on the fixed inputs above."""
    return _grasp_outputs() if name == "grasp" else {name: _switcher_outputs(name)}


REFERENCE: dict[str, list[float]] = {
    'cvae.sample': [
        -0.08441877, 0.021595303, 0.07632396, -0.3916086, -0.9287838, 0.04690622, -0.33250263,
        0.115161225, -0.950436, -1.890639, 0.9134103, 0.9448266, 1.0520073, 0.81088144, 0.4817254,
        -0.06217605, 0.023594175, 0.09074352, -0.5578274, -0.84599984, 0.009184567, -0.41390514,
        0.28298527, -0.8704206, -1.8904009, 0.84979147, 0.89821386, 0.8601942, 0.95284504,
        0.6284014,
    ],
    'cvae.encode': [
        3.5401642, -2.4010224, -1.5898707, 2.3632872, 0.5866989, 0.9947923, -3.2939725, -3.0431712,
        -4.075164, -5.063308, -5.3556237, -5.0874085, -5.6416454, -5.0824723, -4.9839034,
        -5.5114303,
    ],
    'scorer.logits': [
        1.53787, 2.8458788, 2.055995,
    ],
    'switcher': [
        0.8848289, 0.2939093, 0.29204822,
    ],
    'switcher_camera_frame': [
        0.79741555, 0.31376794, 0.3152081,
    ],
    'switcher_ee_pose': [
        -2.1873455, 0.30890638, -2.332549,
    ],
    'switcher_mean_point': [
        -0.24546619, -1.176863, -0.77986807,
    ],
}


@pytest.mark.parametrize("name", ["grasp", *SWITCHER_FILES])
def test_shipped_checkpoint_gives_its_recorded_outputs(name: str) -> None:
    for key, values in _outputs(name).items():
        np.testing.assert_allclose(values, REFERENCE[key], rtol=1e-6, atol=1e-6, err_msg=key)


if __name__ == "__main__":
    # Re-recording is for a deliberate retrain only: print the dict to paste into REFERENCE.
    outputs = {k: v for name in ["grasp", *SWITCHER_FILES] for k, v in _outputs(name).items()}
    print({k: [float(str(np.float32(v))) for v in vs] for k, vs in outputs.items()})
