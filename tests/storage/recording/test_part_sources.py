"""Per-part provenance in recordings: a step names who drove the arm and who drove the hand,
through the codec and a real MCAP file; a file written before the fields existed reads with
both parts under the step's overall source; runs split wherever any of the sources changes."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from protocol.vocabulary import ControlSource, EpisodeOutcome
from storage.recording import EpisodeRecorder, InvalidRecordError, codec, iter_steps
from storage.recording.provenance import control_runs, read_provenance
from storage.recording.reader import StepProvenance, iter_step_provenance
from storage.recording.schemas import SCHEMAS, TOPIC_STEP
from storage.recording.synthetic import (
    COPILOT_PHASES,
    SyntheticControl,
    synthetic_controls,
    synthetic_meta,
    synthetic_step,
)

HZ = 30.0
COPILOT = SyntheticControl(ControlSource.HUMAN, "manual", ControlSource.HUMAN,
                           ControlSource.POLICY_HAND)


def _record(path: Path, controls: list[SyntheticControl]) -> Path:
    recorder = EpisodeRecorder(path, synthetic_meta("ep", control_hz=HZ))
    rng = np.random.default_rng(0)
    for i, control in enumerate(controls):
        assert recorder.write(synthetic_step(i, rng, points=None, env_state=False,
                                             control=control))
    recorder.close(EpisodeOutcome.SUCCEEDED)
    return path


def test_a_step_without_part_sources_has_both_parts_under_its_overall_source() -> None:
    step = synthetic_step(0, np.random.default_rng(0))
    assert step.arm_source is None and step.hand_source is None
    assert step.part_sources == ("human", "human")
    unsaid = dataclasses.replace(step)
    unsaid.control_source = ControlSource.POLICY_GRASP  # None follows the overall source
    assert unsaid.part_sources == ("policy:grasp", "policy:grasp")
    back = codec.decode_step(dict(codec.encode_step(unsaid))[TOPIC_STEP], None, None)
    assert (back.arm_source, back.hand_source) == ("policy:grasp", "policy:grasp")
    split = dataclasses.replace(step, hand_source=ControlSource.POLICY_HAND)
    assert split.part_sources == ("human", "policy:hand")
    with pytest.raises(InvalidRecordError, match="hand_source"):
        dataclasses.replace(step, hand_source="policy:dance")
    with pytest.raises(InvalidRecordError, match="arm_source"):
        dataclasses.replace(step, arm_source="robot")


def test_part_sources_round_trip_through_the_codec() -> None:
    step = synthetic_step(4, np.random.default_rng(1), points=None, env_state=False,
                          control=COPILOT)
    data = dict(codec.encode_step(step))[TOPIC_STEP]
    message = json.loads(data)
    assert (message["control_source"], message["arm_source"], message["hand_source"]) == (
        "human", "human", "policy:hand")
    assert {"arm_source", "hand_source"} <= set(SCHEMAS["tandem.Step"]["properties"])
    back = codec.decode_step(data, None, None)
    assert (back.control_source, back.arm_source, back.hand_source) == (
        "human", "human", "policy:hand")


def test_part_sources_round_trip_through_an_mcap_file(tmp_path: Path) -> None:
    controls = synthetic_controls()
    path = _record(tmp_path / "copilot.mcap", controls)
    steps = list(iter_steps(path))
    assert [(s.control_source, s.trigger, s.arm_source, s.hand_source) for s in steps] == [
        tuple(c) for c in controls]
    rows = list(iter_step_provenance(path))
    assert all(isinstance(row, StepProvenance) for row in rows)
    assert [(r.control_source, r.trigger, r.arm_source, r.hand_source) for r in rows] == [
        tuple(c) for c in controls]


def test_a_file_from_before_part_sources_reads_them_as_the_overall_source(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # The step messages exactly as the recorder wrote them before the fields existed.
    encode = codec.encode_step

    def old_encode(step):  # type: ignore[no-untyped-def]
        messages = []
        for topic, data in encode(step):
            if topic == TOPIC_STEP:
                obj = json.loads(data)
                del obj["arm_source"], obj["hand_source"]
                data = json.dumps(obj).encode()
            messages.append((topic, data))
        return messages

    monkeypatch.setattr(codec, "encode_step", old_encode)
    path = _record(tmp_path / "old.mcap", synthetic_controls(
        [(3, SyntheticControl("hold", "failure:no_input", "hold", "hold")),
         (5, SyntheticControl("human", "manual", "human", "human")),
         (4, SyntheticControl("policy:grasp", "switcher", "policy:grasp", "policy:grasp"))]))
    monkeypatch.undo()
    with open(path, "rb") as stream:
        raw = [json.loads(message.data) for _, _, message in
               make_reader(stream).iter_messages(topics=[TOPIC_STEP])]
    assert raw and not any("arm_source" in m or "hand_source" in m for m in raw)
    steps = list(iter_steps(path))
    assert [(s.arm_source, s.hand_source) for s in steps] == [
        (s.control_source, s.control_source) for s in steps]
    recorded = read_provenance(path)
    assert [(r.source, r.arm_source, r.hand_source, r.start_step, r.end_step)
            for r in recorded.runs] == [("hold", "hold", "hold", 0, 3),
                                        ("human", "human", "human", 3, 8),
                                        ("policy:grasp", "policy:grasp", "policy:grasp", 8, 12)]
    assert recorded.steps_by_part() == {"arm": recorded.steps_by_source(),
                                        "hand": recorded.steps_by_source()}


def test_a_run_ends_wherever_any_source_changes(tmp_path: Path) -> None:
    recorded = read_provenance(_record(tmp_path / "runs.mcap", synthetic_controls()))
    expected, step = [], 0
    for steps, control in COPILOT_PHASES:
        expected.append((control.source, control.trigger, control.arm_source,
                         control.hand_source, step, step + steps))
        step += steps
    assert [(r.source, r.trigger, r.arm_source, r.hand_source, r.start_step, r.end_step)
            for r in recorded.runs] == expected
    # Reach and grasp share overall source and trigger; the hand's source alone splits them.
    assert recorded.runs[1].source == recorded.runs[2].source == "human"
    assert recorded.steps_by_source() == {"hold": 15, "human": 65}
    assert recorded.steps_by_part() == {"arm": {"hold": 15, "human": 65},
                                        "hand": {"hold": 5, "human": 35, "policy:hand": 40}}


def test_rows_of_five_fields_have_no_part_of_their_own() -> None:
    rows = [(0, 0.0, 0, "human", "manual"), (1, 0.1, 1, "human", "manual")]
    (run,) = control_runs(rows, 0.1)
    assert (run.source, run.arm_source, run.hand_source, run.steps) == ("human", "human",
                                                                        "human", 2)
