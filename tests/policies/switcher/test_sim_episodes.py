"""The development data generator, in the real simulator."""

import numpy as np
import pytest

from policies.geometry import pose7_to_matrix
from policies.switcher.sim_episodes import approach_episodes_by_id, simulated_approach_episodes


@pytest.mark.slow
def test_simulated_approaches_are_labelled_where_the_hand_reached_the_pregrasp() -> None:
    from sim.workcell import Workcell

    with Workcell("pick_place") as workcell:
        episodes = simulated_approach_episodes(workcell, 2, seed=3)
        again = approach_episodes_by_id(workcell, [episodes[1].episode_id])[0]
    for episode in episodes:
        s = episode.switch_frame
        assert episode.n_frames == s + 31  # 30 frames of teleoperation after the press
        assert episode.points.shape[1:] == (256, 3) and episode.joint_q.shape[1] == 13
        cloud = episode.points[s]
        palm = pose7_to_matrix(episode.ee_pose[s])[:3, 3]
        # At the press the palm hovers 4-8 cm over the object's top.
        assert 0.03 < palm[2] - cloud[:, 2].max() < 0.09
        start = pose7_to_matrix(episode.ee_pose[0])[:3, 3]
        assert np.linalg.norm(palm - start) > 0.1  # the operator moved there from the rest pose
    # Any attempt can be simulated again on its own, identically.
    assert again.switch_frame == episodes[1].switch_frame
    assert np.allclose(again.joint_q, episodes[1].joint_q)
