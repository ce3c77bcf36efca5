"""The quality flags of a recording, each raised by the stretch it describes and by nothing
else."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from storage.recording.quality import QualityThresholds, assess_steps
from storage.recording.step import StepRecord
from storage.recording.synthetic import synthetic_step

HZ = 30.0
NS = 1_000_000_000


def _episode(n: int = 300) -> list[StepRecord]:
    """A clean episode: a person drives, joints and actions move smoothly, a new sample every
    step, steps on time."""
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        base = synthetic_step(i, rng, points=None, env_state=False)
        smooth = np.full(7, 0.01 * i, dtype=np.float32)
        out.append(dataclasses.replace(base, qpos=smooth, qvel=np.zeros(7, np.float32),
                                       action=smooth, wall_time_ns=int(i * NS / HZ),
                                       control_source="human", trigger="manual"))
    return out


def _flags(steps: list[StepRecord]) -> dict[str, tuple[int, int, int, float]]:
    report = assess_steps(steps, HZ, QualityThresholds())
    return {f.flag: (f.occurrences, f.steps, f.first_step, round(f.worst, 3))
            for f in report.flags}


def test_a_clean_episode_raises_nothing() -> None:
    assert _flags(_episode()) == {}


def test_motionless_needs_the_whole_stretch() -> None:
    steps = _episode()
    for i in range(100, 200):  # 100 steps = 3.3 s still
        steps[i] = dataclasses.replace(steps[i], qpos=steps[99].qpos)
    assert list(_flags(steps)) == ["motionless"]
    assert _flags(steps)["motionless"][:3] == (1, 100, 100)
    for i in range(150, 200):  # only 50 steps (1.7 s) of stillness left
        steps[i] = dataclasses.replace(steps[i], qpos=np.full(7, 0.01 * i, np.float32))
    assert _flags(steps) == {}


def test_an_action_jump_is_jerky() -> None:
    steps = _episode()
    steps[50] = dataclasses.replace(steps[50], action=steps[50].action + 0.5)
    assert _flags(steps) == {"jerky": (1, 2, 50, 0.51)}  # there and back: one stretch


@pytest.mark.parametrize("driver", ["human", "policy:grasp"])
def test_an_input_gap_counts_only_while_a_person_drives(driver: str) -> None:
    steps = _episode()
    for i in range(100, 130):  # one second on the same sample
        steps[i] = dataclasses.replace(steps[i], operator_seq=99, control_source=driver,
                                       trigger="manual" if driver == "human" else "switcher")
    flags = _flags(steps)
    if driver == "human":
        assert flags["input_gap"][:3] == (1, 15, 115)  # past 0.5 s on the sample of step 99
        assert flags["input_gap"][3] == pytest.approx(1.0, abs=0.05)
    else:
        assert "input_gap" not in flags


def test_late_and_missing_steps_are_loop_overruns() -> None:
    steps = _episode()
    for i in range(200, 300):
        steps[i] = dataclasses.replace(steps[i], wall_time_ns=steps[i].wall_time_ns + NS // 10)
    del steps[250]
    flags = _flags(steps)
    assert flags["loop_overrun"][:3] == (2, 2, 200)
