"""The arm script of hand-policy trials: approach, trigger, lift, hold, shake, in that order."""

from __future__ import annotations

import numpy as np

from sim.scripted.hand_trial import TRIAL_PHASES, HandTrialScript, Shake, TrialTiming


def test_the_shake_ramps_in_and_stays_within_its_amplitudes() -> None:
    shake = Shake()
    rng = np.random.default_rng(0)
    phases, rates = rng.uniform(0, 2 * np.pi, 6), rng.uniform(0.7, 1.3, 6)
    np.testing.assert_allclose(shake.offset(0.0, phases, rates), 0.0)
    offsets = np.stack([shake.offset(t, phases, rates) for t in np.arange(0, 10, 0.05)])
    assert np.all(np.abs(offsets[:, :3]) <= shake.amplitude_m + 1e-12)
    assert np.all(np.abs(offsets[:, 3:]) <= shake.amplitude_rad + 1e-12)
    assert np.abs(offsets[:, :3]).max() > 0.8 * shake.amplitude_m  # it does shake


def test_the_script_walks_its_phases_and_triggers_the_grasp_at_close(workcell) -> None:
    cell = workcell("pick_place")
    obs = cell.reset(3)
    timing = TrialTiming(hold=10, shake=20)
    script = HandTrialScript(cell, timing, seed=3)
    seen: list[str] = []
    grasp_from = None
    steps = 0
    while not script.done:
        command = script.act(obs)
        if not seen or seen[-1] != command.phase:
            seen.append(command.phase)
        if command.grasp and grasp_from is None:
            grasp_from = command.phase
        assert command.arm.shape == (len(cell.spec.arm_joint_names),)
        obs = cell.step(np.concatenate([command.arm, command.preshape]))
        steps += 1
    assert seen == list(TRIAL_PHASES)
    assert grasp_from == "close"
    approach = sum(timing.steps(p) + timing.settle for p in TRIAL_PHASES[:4])
    assert steps == approach + sum(timing.steps(p) for p in TRIAL_PHASES[4:8]) + 1


def test_the_cage_approach_comes_down_palm_first_onto_the_object_with_the_hand_open(
        workcell) -> None:
    from sim.scripted.grasps import ability_cage_preshape
    from sim.scripted.motion import pose7_to_matrix

    cell = workcell("pick_place")
    obs = cell.reset(4)
    script = HandTrialScript(cell, TrialTiming(hold=1, shake=1), seed=4, approach="cage")
    command = script.act(obs)
    grasp = script.grasp
    np.testing.assert_array_equal(command.preshape, ability_cage_preshape())
    palm_normal = grasp.ee_pose[:3, 1]
    assert palm_normal[2] < -0.5  # the palm faces down onto the object's top
    # The pre-grasp is back along the palm normal, so the last stretch comes down onto it.
    along = grasp.ee_pose[:3, 3] - grasp.pregrasp[:3, 3]
    np.testing.assert_allclose(along / np.linalg.norm(along), palm_normal, atol=1e-9)
    target = pose7_to_matrix(obs.objects[obs.target_object])[:3, 3]
    assert grasp.ee_pose[2, 3] > target[2]  # the wrist is above the object's centre


def test_a_seed_jitters_its_cage_grip_and_the_same_seed_repeats_it(workcell) -> None:
    cell = workcell("pick_place")
    poses = []
    for seed in (5, 5, 6):
        obs = cell.reset(5)  # the same scene: only the reach's jitter differs
        script = HandTrialScript(cell, seed=seed, approach="cage")
        script.act(obs)
        poses.append(script.grasp.ee_pose)
    np.testing.assert_array_equal(poses[0], poses[1])
    assert not np.allclose(poses[0], poses[2])


def test_an_unknown_approach_is_refused(workcell) -> None:
    import pytest

    from sim.errors import SimError

    with pytest.raises(SimError, match="unknown approach 'sideways'; one of scripted, cage"):
        HandTrialScript(workcell("pick_place"), approach="sideways")
