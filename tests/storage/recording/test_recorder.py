"""EpisodeRecorder: what goes in comes out, bounded memory, durable while running, clear errors."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from storage.recording import (
    EpisodeRecorder,
    InvalidRecordError,
    RecorderClosedError,
    RecorderFailedError,
    RecordingError,
    RecordingFormatError,
    read_episode,
    read_recording_info,
    recover_file,
)
from storage.recording.schemas import (
    TOPIC_EE_POSE,
    TOPIC_ENV_STATE,
    TOPIC_EVENT,
    TOPIC_POINTS,
    TOPIC_STEP,
    TOPIC_TF,
)
from storage.recording.synthetic import synthetic_meta, synthetic_step


def _record(path: Path, count: int, **kwargs: object) -> list:
    rng = np.random.default_rng(0)
    steps = [synthetic_step(i, rng) for i in range(count)]
    recorder = EpisodeRecorder(path, synthetic_meta(), **kwargs)
    for step in steps:
        # Paced a little so the bounded queue never overflows in this test.
        assert recorder.write(step)
        time.sleep(0.0005)
    recorder.event("takeover", 7, {"how": "button"})
    final = {"actors/cube": np.arange(13, dtype=np.float32)}
    summary = recorder.close("succeeded", final_env_state=final)
    assert summary.steps_written == count and summary.steps_dropped == 0
    return steps


def test_round_trip_of_steps_events_meta_and_outcome(tmp_path: Path) -> None:
    path = tmp_path / "episode.mcap"
    steps = _record(path, 40)
    assert not (tmp_path / "episode.mcap.partial").exists()
    meta, stream, events = read_episode(path)
    expected = synthetic_meta().to_dict()
    assert {k: v for k, v in meta.to_dict().items() if k != "started_at_ns"} == {
        k: v for k, v in expected.items() if k != "started_at_ns"}
    assert meta.episode_id == "synthetic-episode" and meta.seed == 7
    back = list(stream)
    assert [s.episode_step for s in back] == list(range(40))
    for original, read in zip(steps, back, strict=True):
        np.testing.assert_array_equal(read.qpos, original.qpos)
        np.testing.assert_array_equal(read.points, original.points)
        assert read.control_source == original.control_source
        assert read.operator_input == original.operator_input
        assert read.env_state is not None and original.env_state is not None
        np.testing.assert_array_equal(read.env_state["actors/cube"],
                                      original.env_state["actors/cube"])
    assert [(e.kind, e.episode_step, e.payload) for e in events] == [
        ("takeover", 7, {"how": "button"})]
    info = read_recording_info(path)
    assert info.outcome == "succeeded" and info.step_count == 40 and info.recovery is None
    assert info.final_env_state is not None
    np.testing.assert_array_equal(info.final_env_state["actors/cube"], np.arange(13))


def test_file_is_a_standard_mcap_with_summary_and_well_known_schemas(tmp_path: Path) -> None:
    path = tmp_path / "episode.mcap"
    _record(path, 10)
    with open(path, "rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert schemas[TOPIC_TF] == "foxglove.FrameTransforms"
        assert schemas[TOPIC_EE_POSE] == "foxglove.PoseInFrame"
        assert schemas[TOPIC_POINTS] == "foxglove.PointCloud"
        assert schemas[TOPIC_STEP] == "tandem.Step"
        assert all(s.encoding == "jsonschema" for s in summary.schemas.values())
        counts = {summary.channels[i].topic: n
                  for i, n in summary.statistics.channel_message_counts.items()}
        assert counts[TOPIC_STEP] == counts[TOPIC_POINTS] == counts[TOPIC_TF] == 10
        assert counts[TOPIC_ENV_STATE] == 11 and counts[TOPIC_EVENT] == 1  # + final state
        assert sum(1 for _ in reader.iter_messages()) == sum(counts.values())
        assert {m.name for m in reader.iter_metadata()} == {"tandem.episode", "tandem.outcome"}


def test_full_queue_drops_and_counts_instead_of_growing(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    steps = [synthetic_step(i, rng) for i in range(600)]
    recorder = EpisodeRecorder(tmp_path / "e.mcap", synthetic_meta(), max_pending=2)
    accepted = sum(recorder.write(step) for step in steps)  # far faster than encoding
    summary = recorder.close("aborted")
    assert summary.steps_dropped > 0
    assert summary.steps_written == accepted == 600 - summary.steps_dropped
    _, stream, events = read_episode(tmp_path / "e.mcap")
    assert sum(1 for _ in stream) == accepted
    drop_events = [e for e in events if e.kind == "recorder.dropped_steps"]
    assert drop_events and drop_events[-1].payload["dropped_total"] == summary.steps_dropped


def test_flushed_steps_are_on_disk_while_recording(tmp_path: Path) -> None:
    recorder = EpisodeRecorder(tmp_path / "live.mcap", synthetic_meta(), flush_interval_s=0.05)
    rng = np.random.default_rng(0)
    for i in range(20):
        recorder.write(synthetic_step(i, rng))
    snapshot = tmp_path / "copy" / "live.mcap.partial"
    snapshot.parent.mkdir()
    recovered_steps = 0
    deadline = time.monotonic() + 30
    while recovered_steps < 20 and time.monotonic() < deadline:
        time.sleep(0.05)
        # What a kill -9 right now would leave behind.
        shutil.copyfile(recorder.partial_path, snapshot)
        recovered = recover_file(snapshot)
        recovered_steps = recovered.steps_recovered
        recovered.path.unlink()
    recorder.close("aborted")
    assert recovered_steps == 20


def test_misuse_gets_clear_errors(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    path = tmp_path / "e.mcap"
    recorder = EpisodeRecorder(path, synthetic_meta())
    with pytest.raises(RecordingError, match="partial"):
        EpisodeRecorder(path, synthetic_meta())  # a second recorder on the same episode
    recorder.write(synthetic_step(5, rng))
    with pytest.raises(InvalidRecordError, match="not after"):
        recorder.write(synthetic_step(5, rng))
    with pytest.raises(InvalidRecordError):
        recorder.write("step")  # type: ignore[arg-type]
    with pytest.raises(InvalidRecordError, match="JSON"):
        recorder.event("marker", 5, {"array": np.zeros(2)})
    with pytest.raises(InvalidRecordError, match="identifier"):
        recorder.event("Big Event", 5)
    with pytest.raises(InvalidRecordError, match="outcome"):
        recorder.close("great")
    with pytest.raises(RecordingFormatError, match="unfinished"):
        read_episode(recorder.partial_path)
    recorder.close("failed", failure_reason="object_dropped")
    with pytest.raises(RecorderClosedError):
        recorder.write(synthetic_step(6, rng))
    with pytest.raises(RecorderClosedError):
        recorder.close("failed")
    with pytest.raises(RecordingError, match="overwrite"):
        EpisodeRecorder(path, synthetic_meta())
    with pytest.raises(InvalidRecordError, match=".mcap"):
        EpisodeRecorder(tmp_path / "e.bag", synthetic_meta())
    with pytest.raises(RecordingError, match="cannot create"):
        EpisodeRecorder(tmp_path / "no" / "such" / "dir.mcap", synthetic_meta())
    assert read_recording_info(path).failure_reason == "object_dropped"


def test_unencodable_operator_input_loses_the_step_not_the_episode(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    recorder = EpisodeRecorder(tmp_path / "e.mcap", synthetic_meta())
    recorder.write(synthetic_step(0, rng))
    bad = synthetic_step(1, rng)
    bad.operator_input = {"raw": object()}
    recorder.write(bad)
    recorder.write(synthetic_step(2, rng))
    summary = recorder.close("succeeded")
    assert (summary.steps_written, summary.steps_dropped) == (2, 1)
    _, stream, events = read_episode(tmp_path / "e.mcap")
    assert [s.episode_step for s in stream] == [0, 2]
    assert [e.kind for e in events] == ["recorder.unencodable_step"]


def test_writer_failure_surfaces_and_leaves_the_partial_for_recovery(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    recorder = EpisodeRecorder(tmp_path / "e.mcap", synthetic_meta(), flush_interval_s=0.01)
    recorder._file.close()  # the disk "goes away" under the writer thread
    recorder.write(synthetic_step(0, rng))
    deadline = time.monotonic() + 30
    with pytest.raises(RecorderFailedError):
        while time.monotonic() < deadline:
            recorder.write(synthetic_step(int(time.monotonic_ns() // 1000), rng))
            time.sleep(0.01)
    with pytest.raises(RecorderFailedError):
        recorder.close("aborted")
    assert recorder.partial_path.exists()


def test_context_manager_closes_as_aborted(tmp_path: Path) -> None:
    with pytest.raises(KeyError), EpisodeRecorder(tmp_path / "e.mcap", synthetic_meta()) as rec:
        rec.write(synthetic_step(0, np.random.default_rng(0)))
        raise KeyError("control loop crashed")
    assert read_recording_info(tmp_path / "e.mcap").outcome == "aborted"
