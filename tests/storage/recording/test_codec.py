"""Message encoding round trips, and that the Foxglove messages follow Foxglove's conventions."""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest

from storage.recording import codec
from storage.recording.errors import RecordingFormatError
from storage.recording.schemas import (
    CHANNELS,
    SCHEMAS,
    TOPIC_EE_POSE,
    TOPIC_ENV_STATE,
    TOPIC_POINTS,
    TOPIC_STEP,
    TOPIC_TF,
)
from storage.recording.step import EpisodeEvent
from storage.recording.synthetic import synthetic_step


def _by_topic(messages: list[tuple[str, bytes]]) -> dict[str, dict]:
    return {topic: json.loads(data) for topic, data in messages}


def test_step_round_trip_is_exact() -> None:
    step = synthetic_step(11, np.random.default_rng(1))
    messages = codec.encode_step(step)
    assert [topic for topic, _ in messages][-1] == TOPIC_STEP  # companions come first
    decoded = _by_topic(messages)
    points = codec.decode_points(json.dumps(decoded[TOPIC_POINTS]).encode())
    _, final, state = codec.decode_env_state(json.dumps(decoded[TOPIC_ENV_STATE]).encode())
    back = codec.decode_step(dict(messages)[TOPIC_STEP], points, state)
    assert not final
    for name in ("episode_step", "sim_time", "wall_time_ns", "control_source", "trigger",
                 "operator_seq", "operator_client_time", "operator_input", "switch_prob",
                 "policy_version", "switcher_version", "latency_ms"):
        assert getattr(back, name) == getattr(step, name), name
    for name in ("action", "policy_proposal", "qpos", "qvel", "ee_pose", "points"):
        # float32 values survive JSON numbers exactly.
        np.testing.assert_array_equal(getattr(back, name), getattr(step, name), err_msg=name)
    assert back.points is not None and back.points.dtype == np.float32
    assert back.env_state is not None and step.env_state is not None
    for key, value in step.env_state.items():
        assert back.env_state[key].dtype == value.dtype
        np.testing.assert_array_equal(back.env_state[key], value)
    np.testing.assert_array_equal(back.object_poses["cube"], step.object_poses["cube"])


def test_foxglove_messages_use_xyzw_quaternions_and_float32_points() -> None:
    step = synthetic_step(0, np.random.default_rng(2))
    decoded = _by_topic(codec.encode_step(step))
    x, y, z, qw, qx, qy, qz = step.ee_pose.astype(float)
    pose = decoded[TOPIC_EE_POSE]["pose"]
    assert pose["position"] == pytest.approx({"x": x, "y": y, "z": z})
    assert pose["orientation"] == pytest.approx({"x": qx, "y": qy, "z": qz, "w": qw})
    transforms = decoded[TOPIC_TF]["transforms"]
    assert [t["child_frame_id"] for t in transforms] == ["ee", "object/cube"]
    assert {t["parent_frame_id"] for t in transforms} == {"base"}
    cloud = decoded[TOPIC_POINTS]
    assert cloud["point_stride"] == 12
    assert [(f["name"], f["offset"], f["type"]) for f in cloud["fields"]] == [
        ("x", 0, 7), ("y", 4, 7), ("z", 8, 7)]
    raw = np.frombuffer(base64.b64decode(cloud["data"]), dtype="<f4").reshape(-1, 3)
    np.testing.assert_array_equal(raw, step.points)
    assert decoded[TOPIC_EE_POSE]["timestamp"]["sec"] == step.wall_time_ns // 1_000_000_000


def test_step_without_points_or_state_has_no_companions() -> None:
    step = synthetic_step(0, np.random.default_rng(3), points=None, env_state=False)
    topics = [topic for topic, _ in codec.encode_step(step)]
    assert topics == [TOPIC_TF, TOPIC_EE_POSE, TOPIC_STEP]


def test_every_channel_has_a_schema() -> None:
    assert {spec.schema for spec in CHANNELS} <= set(SCHEMAS)


def test_event_round_trip_and_malformed_messages() -> None:
    event = EpisodeEvent("takeover", 4, 123, {"how": "button"})
    assert codec.decode_event(codec.encode_event(event)) == event
    with pytest.raises(RecordingFormatError):
        codec.decode_event(b"{not json")
    with pytest.raises(RecordingFormatError):
        codec.decode_step(b'{"episode_step": 1}', None, None)
    with pytest.raises(RecordingFormatError):
        codec.decode_array({"dtype": "<f4", "shape": [3], "data": "AAAA"})
