import numpy as np
from scipy.spatial.transform import Rotation

from policies.grasp.hand_pose import HandPose, decode_hand_poses, encode_hand_poses, pose_dim


def test_encode_decode_round_trip_relative_to_the_cloud_centroid() -> None:
    rng = np.random.default_rng(0)
    wrists = np.tile(np.eye(4), (5, 1, 1))
    wrists[:, :3, :3] = Rotation.random(5, random_state=0).as_matrix()
    wrists[:, :3, 3] = rng.normal(0.4, 0.1, (5, 3))
    fingers = rng.uniform(0, 1.5, (5, 6))
    centroids = rng.normal(0.4, 0.1, (5, 3))
    vectors = encode_hand_poses(wrists, fingers, centroids)
    assert vectors.shape == (5, pose_dim(6))
    assert np.allclose(vectors[:, :3], wrists[:, :3, 3] - centroids)
    for i in range(5):
        w, f = decode_hand_poses(vectors[i : i + 1], centroids[i], np.zeros(6), np.full(6, 2.0))
        assert np.allclose(w[0], wrists[i], atol=1e-9) and np.allclose(f[0], fingers[i])


def test_pregrasp_backs_off_along_the_palm_normal() -> None:
    wrist = np.eye(4)
    wrist[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # palm down
    wrist[:3, 3] = [0.4, 0.0, 0.1]
    pose = HandPose(wrist, np.zeros(6))
    assert np.allclose(pose.palm_normal, [0, 0, -1])
    assert np.allclose(pose.pregrasp(0.06)[:3, 3], [0.4, 0.0, 0.16])
