"""One truth with per-part provenance (both backends): the segments the live journal writes from
the control changes, the recording's runs (`control_runs`) and the index rebuilt from the file
(`reconcile_episode`) are the same segments, part sources included."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from protocol.vocabulary import EpisodeOutcome
from storage.db import (
    Database,
    append_control_segment,
    finish_episode,
    list_control_segments,
    register_policy_version,
)
from storage.reconcile import reconcile_episode
from storage.recording import EpisodeRecorder
from storage.recording.provenance import read_provenance, steps_by_part
from storage.recording.synthetic import (
    COPILOT_PHASES,
    synthetic_controls,
    synthetic_meta,
    synthetic_step,
)
from tests.storage.db.helpers import new_episode, new_session


def _record(path: Path) -> Path:
    recorder = EpisodeRecorder(path, synthetic_meta("copilot"))
    rng = np.random.default_rng(0)
    for i, control in enumerate(synthetic_controls()):
        recorder.write(synthetic_step(i, rng, points=None, env_state=False, control=control))
    recorder.close(EpisodeOutcome.SUCCEEDED)
    return path


def _segments(database: Database, episode_id: object) -> list[tuple[str, ...]]:
    with database.read() as tx:
        return [(s.source.value, s.arm_source.value, s.hand_source.value, s.trigger,
                 str(s.start_step), str(s.end_step))
                for s in list_control_segments(tx, episode_id)]  # type: ignore[arg-type]


def test_journal_file_and_reconciled_index_agree_on_part_sources(database: Database,
                                                                tmp_path: Path) -> None:
    recorded = read_provenance(_record(tmp_path / "copilot.mcap"))
    runs = [(r.source, r.arm_source, r.hand_source, r.trigger, str(r.start_step),
             str(r.end_step)) for r in recorded.runs]

    with database.transaction() as tx:
        episode = new_episode(tx, new_session(tx, mode="copilot"))
        # What the live journal writes: the episode's start, then every control change as the
        # worker announced it, a state change that moves nobody's command included.
        step = 0
        for steps, control in COPILOT_PHASES:
            append_control_segment(tx, episode.id, source=control.source,
                                   trigger=control.trigger, start_step=step,
                                   arm_source=control.arm_source,
                                   hand_source=control.hand_source)
            if step == 25:
                append_control_segment(tx, episode.id, source=control.source,
                                       trigger=control.trigger, start_step=40,
                                       arm_source=control.arm_source,
                                       hand_source=control.hand_source)
            step += steps
        finish_episode(tx, episode.id, status="succeeded", step_count=step)
    assert _segments(database, episode.id) == runs

    with database.transaction() as tx:
        reconcile_episode(tx, episode.id, recorded)
    assert _segments(database, episode.id) == runs
    assert recorded.steps_by_part() == steps_by_part(recorded.runs) == {
        "arm": {"hold": 15, "human": 65}, "hand": {"hold": 5, "human": 35, "policy:hand": 40}}


def test_reconciled_segments_keep_the_version_a_policy_drove_them_with(database: Database,
                                                                       tmp_path: Path) -> None:
    with database.transaction() as tx:
        hand = register_policy_version(tx, kind="hand", checkpoint_key="hand.pt").id
        episode = new_episode(tx, new_session(tx, mode="copilot")).id
    recorder = EpisodeRecorder(tmp_path / "versioned.mcap", synthetic_meta("versioned"))
    rng = np.random.default_rng(0)
    for i, control in enumerate(synthetic_controls()):
        step = synthetic_step(i, rng, points=None, env_state=False, control=control)
        step.policy_version = "hand@1"  # every step records the version the session ran
        recorder.write(step)
    recorder.close(EpisodeOutcome.SUCCEEDED)
    recorded = read_provenance(tmp_path / "versioned.mcap")
    plain = read_provenance(_record(tmp_path / "plain.mcap"))
    # The version is carried, not a run boundary of its own.
    assert [(r.source, r.start_step) for r in recorded.runs] == [
        (r.source, r.start_step) for r in plain.runs]

    with database.transaction() as tx:
        reconcile_episode(tx, episode, recorded)
    with database.read() as tx:
        linked = [(s.hand_source.value, s.policy_version_id)
                  for s in list_control_segments(tx, episode)]
    assert linked and all((version == hand) == (source == "policy:hand")
                          for source, version in linked), linked
