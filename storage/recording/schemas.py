"""Topics and JSON schemas of a Tandem recording.

Poses, transforms and the point cloud use Foxglove's well-known schemas (``foxglove.*``, JSON
encoding: bytes are base64 strings, quaternions are x, y, z, w) so that a recording opens in
Foxglove with a 3D panel out of the box. Provenance that has no well-known schema goes on
``tandem.*`` channels. Everything is JSON so that any MCAP tool can read it without code
generation; the numeric vectors in ``tandem.Step`` are plain arrays so Foxglove can plot them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

#: MCAP profile of the files (empty = no ROS profile), and the writer's library string.
PROFILE = ""
LIBRARY = "tandem-recorder/1"
#: Name of the metadata record that holds ``EpisodeMeta``; its ``format`` key versions the layout.
META_RECORD = "tandem.episode"
META_FORMAT = "tandem.episode/1"
#: Name of the metadata record written by ``close`` (or by recovery) with the outcome.
OUTCOME_RECORD = "tandem.outcome"

TOPIC_STEP = "/tandem/step"
TOPIC_EVENT = "/tandem/event"
TOPIC_ENV_STATE = "/tandem/env_state"
TOPIC_TF = "/tf"
TOPIC_EE_POSE = "/robot/ee_pose"
TOPIC_POINTS = "/objects/points"

#: Frame names on ``/tf``: everything is expressed in the robot base frame.
BASE_FRAME = "base"
EE_FRAME = "ee"
OBJECT_FRAME_PREFIX = "object/"

#: Foxglove ``NumericType`` value for float32 fields in ``PackedElementField``.
FOXGLOVE_FLOAT32 = 7

_TIME = {
    "type": "object",
    "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer",
                                                                      "minimum": 0}},
}
_VECTOR3 = {
    "type": "object",
    "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}},
}
_QUATERNION = {
    "type": "object",
    "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"},
                   "w": {"type": "number"}},
}
_POSE = {"type": "object", "properties": {"position": _VECTOR3, "orientation": _QUATERNION}}
_FRAME_TRANSFORM = {
    "type": "object",
    "title": "foxglove.FrameTransform",
    "properties": {
        "timestamp": _TIME,
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": _VECTOR3,
        "rotation": _QUATERNION,
    },
}
_NULLABLE_NUMBER = {"type": ["number", "null"]}
_NUMBER_ARRAY = {"type": "array", "items": {"type": "number"}}
_ENCODED_ARRAY = {
    "type": "object",
    "properties": {
        "dtype": {"type": "string"},
        "shape": {"type": "array", "items": {"type": "integer"}},
        "data": {"type": "string", "contentEncoding": "base64"},
    },
}

SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.FrameTransforms": {
        "type": "object",
        "title": "foxglove.FrameTransforms",
        "properties": {"transforms": {"type": "array", "items": _FRAME_TRANSFORM}},
    },
    "foxglove.PoseInFrame": {
        "type": "object",
        "title": "foxglove.PoseInFrame",
        "properties": {"timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE},
    },
    "foxglove.PointCloud": {
        "type": "object",
        "title": "foxglove.PointCloud",
        "properties": {
            "timestamp": _TIME,
            "frame_id": {"type": "string"},
            "pose": _POSE,
            "point_stride": {"type": "integer", "minimum": 0},
            "fields": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {
                        "name": {"type": "string"},
                        "offset": {"type": "integer", "minimum": 0},
                        "type": {"type": "integer"},
                    },
                },
            },
            "data": {"type": "string", "contentEncoding": "base64"},
        },
    },
    "tandem.Step": {
        "type": "object",
        "title": "tandem.Step",
        "description": "One control step with provenance; observation taken before the action. "
                       "Poses are [x, y, z, qw, qx, qy, qz] in the robot base frame. "
                       "control_source: who held the robot's authority; arm_source, "
                       "hand_source: who produced each part's command (absent: control_source). "
                       "hand_reason: why the hand policy held its last command (unusable "
                       "fingertip sensing), else null or absent. policy_uncertainty: the task "
                       "policy's per-step uncertainty (autonomy), else null or absent.",
        "properties": {
            "episode_step": {"type": "integer"},
            "sim_time": {"type": "number"},
            "wall_time_ns": {"type": "integer"},
            "control_source": {"type": "string"},
            "arm_source": {"type": "string"},
            "hand_source": {"type": "string"},
            "trigger": {"type": "string"},
            "intervention": {"type": "boolean"},
            "operator_seq": {"type": ["integer", "null"]},
            "operator_client_time": _NULLABLE_NUMBER,
            "operator_input": {"type": ["object", "null"]},
            "action": _NUMBER_ARRAY,
            "policy_proposal": {"type": ["array", "null"], "items": {"type": "number"}},
            "switch_prob": _NULLABLE_NUMBER,
            "policy_version": {"type": ["string", "null"]},
            "switcher_version": {"type": ["string", "null"]},
            "hand_reason": {"type": ["string", "null"]},
            "policy_uncertainty": _NULLABLE_NUMBER,
            "latency_ms": _NULLABLE_NUMBER,
            "qpos": _NUMBER_ARRAY,
            "qvel": _NUMBER_ARRAY,
            "ee_pose": _NUMBER_ARRAY,
            "object_poses": {"type": "object", "additionalProperties": _NUMBER_ARRAY},
            "has_points": {"type": "boolean"},
            "has_env_state": {"type": "boolean"},
        },
    },
    "tandem.EnvState": {
        "type": "object",
        "title": "tandem.EnvState",
        "description": "Flattened simulator state (key -> array) for replay and rewind.",
        "properties": {
            "episode_step": {"type": "integer"},
            "final": {"type": "boolean"},
            "arrays": {"type": "object", "additionalProperties": _ENCODED_ARRAY},
        },
    },
    "tandem.Event": {
        "type": "object",
        "title": "tandem.Event",
        "properties": {
            "kind": {"type": "string"},
            "episode_step": {"type": "integer"},
            "wall_time_ns": {"type": "integer"},
            "payload": {"type": "object"},
        },
    },
}


@dataclass(frozen=True)
class ChannelSpec:
    """One channel of a recording: its topic and the name of its schema in :data:`SCHEMAS`."""

    topic: str
    schema: str


CHANNELS: tuple[ChannelSpec, ...] = (
    ChannelSpec(TOPIC_STEP, "tandem.Step"),
    ChannelSpec(TOPIC_EVENT, "tandem.Event"),
    ChannelSpec(TOPIC_ENV_STATE, "tandem.EnvState"),
    ChannelSpec(TOPIC_TF, "foxglove.FrameTransforms"),
    ChannelSpec(TOPIC_EE_POSE, "foxglove.PoseInFrame"),
    ChannelSpec(TOPIC_POINTS, "foxglove.PointCloud"),
)


def schema_bytes(name: str) -> bytes:
    """The JSON-schema document of ``name`` as MCAP schema data."""
    return json.dumps(SCHEMAS[name], separators=(",", ":")).encode()
