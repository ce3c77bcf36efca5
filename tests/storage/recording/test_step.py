"""StepRecord / EpisodeMeta contracts: what is accepted, what is refused with a clear error."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from protocol.vocabulary import ControlSource, EpisodeOutcome, EventKind
from storage.errors import StorageError
from storage.recording.errors import InvalidRecordError
from storage.recording.step import (
    CONTROL_SOURCES,
    OUTCOMES,
    EpisodeMeta,
    StepRecord,
    is_intervention,
    is_valid_event_kind,
    is_valid_trigger,
)
from storage.recording.synthetic import synthetic_meta, synthetic_step


@pytest.fixture
def step() -> StepRecord:
    return synthetic_step(3, np.random.default_rng(0))


def test_a_synthetic_step_is_valid(step: StepRecord) -> None:
    assert step.episode_step == 3


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("control_source", "robot", "control_source"),
        ("control_source", "policy:dance", "control_source"),
        ("trigger", "failure:Object Dropped", "trigger"),
        ("trigger", "takeover:voice", "trigger"),
        ("episode_step", -1, "episode_step"),
        ("episode_step", True, "episode_step"),
        ("ee_pose", np.zeros(6), "ee_pose"),
        ("qvel", np.zeros(3), "qvel"),
        ("action", np.zeros((2, 2)), "action"),
        ("points", np.zeros((5, 2)), "points"),
        ("switch_prob", 1.5, "switch_prob"),
        ("object_poses", {"cube": np.zeros(3)}, "cube"),
        ("env_state", {}, "env_state"),
        ("wall_time_ns", 1.5, "wall_time_ns"),
    ],
)
def test_bad_fields_are_refused(step: StepRecord, field: str, value: object,
                                message: str) -> None:
    with pytest.raises(InvalidRecordError, match=message) as raised:
        dataclasses.replace(step, **{field: value})
    assert isinstance(raised.value, StorageError) and isinstance(raised.value, ValueError)


def test_vocabulary_matches_the_provenance_contract() -> None:
    for trigger in ("manual", "switcher", "failure:object_dropped", "takeover:button",
                    "takeover:motion"):
        assert is_valid_trigger(trigger)
    assert not is_valid_trigger("manualx")
    assert is_intervention("human") and is_intervention("human:correction")
    assert not is_intervention("policy:task") and not is_intervention("hold")
    assert is_valid_event_kind("control") and not is_valid_event_kind("Control Change")
    assert is_valid_event_kind("control_change")  # what older recordings (and the worker) wrote


def test_the_recordings_speak_the_shared_vocabulary() -> None:
    assert CONTROL_SOURCES == {source.value for source in ControlSource}
    assert OUTCOMES == {outcome.value for outcome in EpisodeOutcome}
    assert all(is_valid_event_kind(kind) for kind in EventKind)


def test_meta_round_trips_and_keeps_unknown_keys() -> None:
    meta = synthetic_meta()
    data = meta.to_dict()
    assert EpisodeMeta.from_dict(data) == meta
    data["added_by_a_newer_writer"] = 1
    assert EpisodeMeta.from_dict(data).extra == {"added_by_a_newer_writer": 1}


def test_meta_requires_its_identity() -> None:
    with pytest.raises(InvalidRecordError, match="episode_id"):
        dataclasses.replace(synthetic_meta(), episode_id="")
    with pytest.raises(InvalidRecordError, match="control_hz"):
        dataclasses.replace(synthetic_meta(), control_hz=0)
    with pytest.raises(InvalidRecordError, match="incomplete"):
        EpisodeMeta.from_dict({"episode_id": "x"})
