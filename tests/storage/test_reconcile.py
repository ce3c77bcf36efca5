"""Reconciliation rewrites an episode's index rows to what its recording holds (both backends)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from storage.db import (
    Database,
    append_control_segment,
    get_episode,
    list_control_segments,
    mark_episode_interrupted,
)
from storage.db.vocabulary import EpisodeStatus
from storage.reconcile import RECONCILED_KEY, reconcile_episode
from storage.recording import EpisodeRecorder
from storage.recording.provenance import read_provenance
from storage.recording.recovery import recover_file
from storage.recording.synthetic import synthetic_meta, synthetic_step
from tests.storage.db.helpers import new_episode, new_session


def _record(path: Path, steps: int, outcome: str | None) -> Path:
    """Synthetic steps: human for 40, the grasp policy for 10, and so on (synthetic_step).

    ``outcome=None``: a crash. The partial file as it stood mid-recording is copied aside, the
    way a killed recorder would have left it; the path returned is that ``.partial``.
    """
    rng = np.random.default_rng(0)
    recorder = EpisodeRecorder(path, synthetic_meta("ep"), flush_interval_s=0.01)
    for i in range(steps):
        recorder.write(synthetic_step(i, rng, points=None, env_state=False))
        time.sleep(0.001)
    if outcome is None:
        time.sleep(0.1)  # let the last flush land
        crashed = path.with_name(path.name.replace(".mcap", "-crashed.mcap.partial"))
        crashed.write_bytes(recorder.partial_path.read_bytes())
        recorder.close("aborted")
        return crashed
    recorder.close(outcome)
    return path


def test_provenance_groups_steps_into_runs(tmp_path: Path) -> None:
    recorded = read_provenance(_record(tmp_path / "a.mcap", 95, "succeeded"))
    assert recorded.steps == 95 and recorded.outcome == "succeeded"
    assert [(r.source, r.trigger, r.start_step, r.end_step) for r in recorded.runs] == [
        ("human", "manual", 0, 40), ("policy:grasp", "switcher", 40, 50),
        ("human", "manual", 50, 90), ("policy:grasp", "switcher", 90, 95)]
    assert recorded.steps_by_source() == {"human": 80, "policy:grasp": 15}
    assert recorded.runs[1].start_sim_time == pytest.approx(40 / 30)
    assert recorded.sim_duration_s == pytest.approx(95 / 30)


def test_reconcile_replaces_a_crash_cut_index_with_the_file(database: Database,
                                                            tmp_path: Path) -> None:
    recorded = read_provenance(_record(tmp_path / "b.mcap", 60, "aborted"))
    with database.transaction() as tx:
        episode = new_episode(tx, new_session(tx))
        append_control_segment(tx, episode.id, source="hold", trigger="failure:no_input",
                               start_step=0)
        append_control_segment(tx, episode.id, source="human", trigger="manual", start_step=3)
        mark_episode_interrupted(tx, episode.id, step_count=0, reason="worker exited")
    for _ in range(2):  # idempotent
        with database.transaction() as tx:
            reconcile_episode(tx, episode.id, recorded, recording_key="recordings/s/b.mcap")
    with database.read() as tx:
        row = get_episode(tx, episode.id)
        segments = [(s.ordinal, s.source.value, s.start_step, s.end_step)
                    for s in list_control_segments(tx, episode.id)]
    assert (row.status, row.step_count, row.recording_key) == (
        EpisodeStatus.ABORTED, 60, "recordings/s/b.mcap")
    assert row.extra[RECONCILED_KEY] == "b.mcap"
    assert segments == [(0, "human", 0, 40), (1, "policy:grasp", 40, 50), (2, "human", 50, 60)]


def test_a_recovered_file_reconciles_as_interrupted(database: Database, tmp_path: Path) -> None:
    recovered = recover_file(_record(tmp_path / "c.mcap", 45, None))
    recorded = read_provenance(recovered.path)
    assert recorded.recovered and recorded.outcome == "interrupted"
    with database.transaction() as tx:
        episode = new_episode(tx, new_session(tx))
        reconcile_episode(tx, episode.id, recorded, failure_reason="worker exited with code -9")
    with database.read() as tx:
        row = get_episode(tx, episode.id)
    assert row.status == EpisodeStatus.INTERRUPTED and row.step_count == recorded.steps
    assert row.failure_reason == "worker exited with code -9"
