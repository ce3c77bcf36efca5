"""Demonstrations into samples: action chunks, carried clouds, auxiliary targets, the split."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from policies.task.dataset import (
    action_chunks,
    aux_dim,
    chunk_index,
    episode_arrays,
    split_demonstrations,
    stack_samples,
)
from policies.task.features import InputSpec
from tests.policies.task.tiny_data import N_ARM, N_HAND, SPEC, tiny_demonstrations


def test_a_chunk_holds_the_next_motions_of_the_end_effector_and_the_hand_targets(arm) -> None:
    rest = np.asarray(SPEC.rest_arm_q)
    arm_targets = np.stack([rest + 0.02 * t * np.eye(N_ARM)[1] for t in range(4)])
    hand = np.arange(4 * N_HAND, dtype=float).reshape(4, N_HAND)
    chunks = action_chunks(np.concatenate([arm_targets, hand], axis=1), arm_targets, arm, 3)
    assert chunks.shape == (4, 3, 6 + N_HAND) and chunk_index(4, 3)[3].tolist() == [3, 3, 3]
    np.testing.assert_allclose(chunks[:, 0, :6], 0.0, atol=1e-9)  # step t from step t: still
    expected = arm.poses(arm_targets[2])[:3, 3] - arm.poses(arm_targets[0])[:3, 3]
    np.testing.assert_allclose(chunks[0, 2, :3], expected, atol=1e-9)
    np.testing.assert_array_equal(chunks[0, 1, 6:], hand[1])
    np.testing.assert_array_equal(chunks[3, 2], chunks[3, 0])  # past the end: the last one


def test_clouds_are_carried_over_hidden_steps_and_steps_before_any_are_left_out(arm) -> None:
    demo = tiny_demonstrations(1)[0]
    frames = list(demo.frames)
    frames[0] = replace(frames[0], points=None)  # never seen yet: left out
    frames[5] = replace(frames[5], points=None)  # hidden in the hand: the last cloud
    demo = replace(demo, frames=frames)
    spec = InputSpec(N_ARM, N_HAND, "points", ("box",), n_points=16)
    arrays = episode_arrays(demo, spec, arm, chunk=2)
    assert arrays is not None and arrays.n_steps == demo.n_steps - 1
    assert arrays.clouds is not None and arrays.clouds.shape == (demo.n_steps - 1, 16, 3)
    np.testing.assert_array_equal(arrays.clouds[4], arrays.clouds[3])  # frame 5 = frame 4's
    assert arrays.aux.shape == (demo.n_steps - 1, aux_dim(spec)) and aux_dim(spec) == 9
    assert arrays.closed[0] == 0.0 and arrays.closed[-1] == 1.0  # the hand closes half-way
    again = episode_arrays(demo, spec, arm, chunk=2)
    assert again is not None and again.clouds is not None
    assert np.array_equal(again.clouds, arrays.clouds)  # seeded


def test_the_split_is_by_episode_and_does_not_depend_on_order(arm) -> None:
    demos = tiny_demonstrations(10)
    train, held = split_demonstrations(demos)
    assert len(held) == 2 and len(train) == 8
    train_r, held_r = split_demonstrations(list(reversed(demos)))
    assert [d.episode_id for d in held] == [d.episode_id for d in held_r]
    assert split_demonstrations(demos[:1]) == (demos[:1], [])
    spec = InputSpec(N_ARM, N_HAND, "pose", ("box",))
    samples = stack_samples([a for d in train if (a := episode_arrays(d, spec, arm, 1))])
    assert samples.n == sum(d.n_steps for d in train) and samples.clouds is None
    assert samples.episode.max() == len(train) - 1
