"""Recovery of recordings cut short: every prefix of a partial file becomes a valid MCAP."""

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
    iter_steps,
    read_events,
    read_recording_info,
    recover_interrupted,
)
from storage.recording.recovery import recover_file
from storage.recording.synthetic import synthetic_meta, synthetic_step


@pytest.fixture(scope="module")
def partial_bytes(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """The partial file of a recording flushed many times, as a crash would leave it."""
    directory = tmp_path_factory.mktemp("live")
    rng = np.random.default_rng(0)
    recorder = EpisodeRecorder(directory / "e.mcap", synthetic_meta(), flush_interval_s=0.01)
    for i in range(60):
        recorder.write(synthetic_step(i, rng))
        if i == 30:
            recorder.event("takeover", i, {"how": "motion"})
        time.sleep(0.002)
    time.sleep(0.1)  # let the last flush land
    data = recorder.partial_path.read_bytes()
    recorder.close("aborted")
    return data


def _assert_valid_mcap(path: Path) -> int:
    with open(path, "rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        assert reader.get_summary() is not None
        return sum(1 for _ in reader.iter_messages())


def test_every_truncation_recovers_to_a_contiguous_prefix(tmp_path: Path,
                                                          partial_bytes: bytes) -> None:
    rng = np.random.default_rng(1)
    cuts = sorted({len(partial_bytes), *rng.integers(0, len(partial_bytes), 25).tolist()})
    previous = -1
    for n, cut in enumerate(cuts):
        directory = tmp_path / f"cut-{n}"
        directory.mkdir()
        (directory / "e.mcap.partial").write_bytes(partial_bytes[:cut])
        [recovered] = recover_interrupted(directory)
        assert recovered.path == directory / "e.mcap"
        assert not (directory / "e.mcap.partial").exists()
        _assert_valid_mcap(recovered.path)
        steps = [s.episode_step for s in iter_steps(recovered.path)]
        assert steps == list(range(len(steps)))
        assert len(steps) >= previous  # a longer prefix never recovers less
        previous = len(steps)
        assert recovered.steps_recovered == len(steps)
        assert recovered.outcome == "interrupted"
        if recovered.meta is not None:  # the metadata is durable right after open
            assert recovered.episode_id == "synthetic-episode"
            info = read_recording_info(recovered.path)
            assert info.outcome == "interrupted" and info.recovery is not None
    assert previous == 60  # the whole partial holds every step written before the snapshot


def test_garbage_tail_is_discarded_and_reported(tmp_path: Path, partial_bytes: bytes) -> None:
    (tmp_path / "e.mcap.partial").write_bytes(partial_bytes + b"\x05" + b"\xff" * 500)
    [recovered] = recover_interrupted(tmp_path)
    assert recovered.bytes_discarded == 501
    assert recovered.steps_recovered == 60
    assert [e.kind for e in read_events(recovered.path)] == ["takeover"]


def test_corrupted_chunk_stops_recovery_there(tmp_path: Path, partial_bytes: bytes) -> None:
    damaged = bytearray(partial_bytes)
    middle = len(damaged) // 2
    damaged[middle:middle + 64] = bytes(64)
    (tmp_path / "e.mcap.partial").write_bytes(bytes(damaged))
    [recovered] = recover_interrupted(tmp_path)
    steps = [s.episode_step for s in iter_steps(recovered.path)]
    assert 0 < len(steps) < 60 and steps == list(range(len(steps)))


def test_empty_and_foreign_partials_become_valid_empty_recordings(tmp_path: Path) -> None:
    (tmp_path / "a.mcap.partial").write_bytes(b"")
    (tmp_path / "b.mcap.partial").write_bytes(b"not an mcap file at all")
    recovered = recover_interrupted(tmp_path)
    assert sorted(r.path.name for r in recovered) == ["a.mcap", "b.mcap"]
    for r in recovered:
        assert r.meta is None and r.episode_id is None and r.steps_recovered == 0
        assert _assert_valid_mcap(r.path) == 0


def test_finished_but_unrenamed_keeps_its_outcome(tmp_path: Path) -> None:
    recorder = EpisodeRecorder(tmp_path / "done.mcap", synthetic_meta())
    recorder.write(synthetic_step(0, np.random.default_rng(0)))
    recorder.close("succeeded")
    # As if the process died between writing the footer and the rename.
    shutil.move(tmp_path / "done.mcap", tmp_path / "done.mcap.partial")
    [recovered] = recover_interrupted(tmp_path)
    assert recovered.outcome == "succeeded" and recovered.steps_recovered == 1


def test_stale_partial_beside_its_published_file_is_removed(tmp_path: Path,
                                                            partial_bytes: bytes) -> None:
    (tmp_path / "e.mcap.partial").write_bytes(partial_bytes)
    [first] = recover_interrupted(tmp_path)
    (tmp_path / "e.mcap.partial").write_bytes(partial_bytes[:100])  # died before unlink
    (tmp_path / "e.mcap.recovering").write_bytes(b"half a file")
    [second] = recover_interrupted(tmp_path)
    assert second.path == first.path and second.steps_recovered == 60
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.mcap"]
    assert recover_interrupted(tmp_path) == []


def test_nested_directories_and_missing_directory(tmp_path: Path, partial_bytes: bytes) -> None:
    nested = tmp_path / "session-1" / "episodes"
    nested.mkdir(parents=True)
    (nested / "e.mcap.partial").write_bytes(partial_bytes)
    assert [r.path for r in recover_interrupted(tmp_path)] == [nested / "e.mcap"]
    assert recover_interrupted(tmp_path / "absent") == []
    with pytest.raises(InvalidRecordError, match="partial"):
        recover_file(nested / "e.mcap")


def test_an_independent_mcap_checker_accepts_recovered_files(tmp_path: Path,
                                                             partial_bytes: bytes) -> None:
    """rerun's MCAP checker (Rust, not the Python mcap library) reads the rewritten file."""
    import subprocess
    import sys

    rerun = Path(sys.executable).parent / "rerun"
    (tmp_path / "e.mcap.partial").write_bytes(partial_bytes[: len(partial_bytes) * 2 // 3])
    [recovered] = recover_interrupted(tmp_path)
    checked = subprocess.run([rerun, "mcap", "check", recovered.path], capture_output=True,
                             text=True, timeout=120, check=False)
    assert checked.returncode == 0, checked.stdout + checked.stderr
    lines = [line for line in checked.stdout.splitlines() if "/tandem/step" in line]
    assert lines and lines[0].split()[0] == "ok"
