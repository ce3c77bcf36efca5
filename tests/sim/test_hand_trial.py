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
