"""Where a Table I episode's time goes, read from the recordings a modes run leaves."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from server.evaluation.cells import CELLS
from server.evaluation.phases import episode_phases, split_phases, summarise_phases
from server.evaluation.records import EpisodeRecord, RecordFile
from storage.recording import EpisodeRecorder
from storage.recording.provenance import control_runs
from storage.recording.synthetic import synthetic_meta, synthetic_step

HZ = 20.0


def _runs(sources: list[tuple[str, int]]):  # (source, steps) in order
    rows, step = [], 0
    for source, n in sources:
        for _ in range(n):
            rows.append((step, step / HZ, step, source, "manual"))
            step += 1
    return control_runs(rows, 1 / HZ)


def test_steps_split_into_approach_policy_between_after_and_hold() -> None:
    runs = _runs([("hold", 4), ("human", 40), ("policy:grasp", 30), ("human", 6),
                  ("policy:grasp", 20), ("human", 50), ("hold", 2)])
    assert split_phases(runs, HZ) == pytest.approx({"approach": 2.0, "policy": 2.5, "between": 0.3,
                                                    "after": 2.5, "hold": 0.3})
    # Teleop: every human step is the approach (there is no policy to split it).
    assert split_phases(_runs([("human", 100)]), HZ)["approach"] == 5.0


def _recording(path: Path, seed: int, sources: list[tuple[str, int]]) -> None:
    meta = dataclasses.replace(synthetic_meta(path.stem, control_hz=HZ), seed=seed)
    recorder = EpisodeRecorder(path, meta)
    rng, index = np.random.default_rng(seed), 0
    for source, n in sources:
        for _ in range(n):
            step = synthetic_step(index, rng, points=None, env_state=False)
            step.control_source, step.trigger = source, "manual"
            recorder.write(step)
            index += 1
    recorder.close("succeeded")


def _record(cell: str, seed: int, success: bool, session: str) -> EpisodeRecord:
    c = CELLS[cell]
    return EpisodeRecord(task="pick_place", cell=cell, mode=c.mode, device=c.device,
                         robot="xarm7_ability", seed=seed,
                         outcome="succeeded" if success else "failed", reason=None,
                         success=success, wall_s=5.0, sim_time_s=5.0, steps=100,
                         loop_overruns=0, target_object="box_00", session_id=session, assist={})


@pytest.fixture
def modes_run(tmp_path: Path) -> tuple[Path, Path]:
    """What `tandem eval modes` leaves: a JSONL of records and a data dir of recordings."""
    data = tmp_path / "data"
    (data / "recordings" / "s1").mkdir(parents=True)
    (data / "recordings" / "s2").mkdir(parents=True)
    _recording(data / "recordings" / "s1" / "s1-0000.mcap", 3, [("human", 60)])
    _recording(data / "recordings" / "s1" / "s1-0001.mcap", 4, [("human", 80)])
    _recording(data / "recordings" / "s2" / "s2-0000.mcap", 3,
               [("human", 20), ("policy:grasp", 40), ("human", 30)])
    results = RecordFile(tmp_path / "run.jsonl")
    for record in (_record("teleop-vr", 3, True, "s1"), _record("teleop-vr", 4, True, "s1"),
                   _record("assist-manual-vr", 3, True, "s2"),
                   _record("assist-manual-vr", 4, False, "s2")):  # a failure: not counted
        results.append(record)
    return results.path, data


def test_cells_average_their_successful_episodes(modes_run: tuple[Path, Path]) -> None:
    results, data = modes_run
    records, _ = RecordFile(results).load()
    rows = summarise_phases(episode_phases(records, data), ["teleop-vr", "assist-manual-vr"])
    assert [(r.cell, r.episodes) for r in rows] == [("teleop-vr", 2), ("assist-manual-vr", 1)]
    assert rows[0].mean_seconds["approach"] == pytest.approx(3.5) and rows[0].total == 3.5
    assert rows[1].mean_seconds == pytest.approx(
        {"approach": 1.0, "policy": 2.0, "between": 0.0, "after": 1.5, "hold": 0.0})


def test_the_command_prints_the_table_and_refuses_a_wrong_data_dir(
        modes_run: tuple[Path, Path], tmp_path: Path) -> None:
    results, data = modes_run
    command = [sys.executable, "-m", "server.cli", "eval", "phases", "--results", str(results)]
    done = subprocess.run([*command, "--data-dir", str(data)], capture_output=True, text=True,
                          timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert "| pick_place | assist-manual-vr | 1 | 1.00 | 2.00 | 0.00 | 1.50 | 0.00 | 4.50 |" in (
        done.stdout)
    wrong = subprocess.run([*command, "--data-dir", str(tmp_path / "nowhere")],
                           capture_output=True, text=True, timeout=120, check=False)
    assert wrong.returncode == 1 and "no recordings under" in wrong.stderr
    assert "Traceback" not in wrong.stderr
