"""Encoding of steps, events and env states into the recording's JSON messages, and back.

Pure functions with no I/O, so the round trip is tested without files. Decoded numeric vectors
are float64 (JSON numbers; a float32 value round-trips exactly); the point cloud and env states
keep their dtype because they travel as base64 bytes.
"""

from __future__ import annotations

import base64
import json
from typing import Any

import numpy as np

from storage.recording.errors import RecordingFormatError
from storage.recording.schemas import (
    BASE_FRAME,
    EE_FRAME,
    FOXGLOVE_FLOAT32,
    OBJECT_FRAME_PREFIX,
    TOPIC_EE_POSE,
    TOPIC_ENV_STATE,
    TOPIC_POINTS,
    TOPIC_STEP,
    TOPIC_TF,
)
from storage.recording.step import EpisodeEvent, StepRecord, is_intervention

_COMPACT = (",", ":")


def _dumps(obj: Any) -> bytes:
    return json.dumps(obj, separators=_COMPACT).encode()


def _loads(data: bytes, what: str) -> Any:
    try:
        return json.loads(data)
    except (ValueError, UnicodeDecodeError) as exc:
        raise RecordingFormatError(f"malformed {what} message: {exc}") from exc


def foxglove_time(wall_time_ns: int) -> dict[str, int]:
    """Foxglove ``Time`` of a nanosecond timestamp."""
    sec, nsec = divmod(wall_time_ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def foxglove_pose(pose_xyz_wxyz: np.ndarray) -> dict[str, dict[str, float]]:
    """Foxglove ``Pose`` (quaternion x, y, z, w) of a Tandem pose (xyz + quaternion wxyz)."""
    x, y, z, qw, qx, qy, qz = (float(v) for v in pose_xyz_wxyz)
    return {"position": {"x": x, "y": y, "z": z},
            "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}


def encode_array(array: np.ndarray) -> dict[str, Any]:
    """An array as ``{dtype, shape, data: base64 of its C-order bytes}``."""
    contiguous = np.ascontiguousarray(array)
    return {
        "dtype": contiguous.dtype.str,
        "shape": list(contiguous.shape),
        "data": base64.b64encode(contiguous.tobytes()).decode("ascii"),
    }


def decode_array(encoded: dict[str, Any]) -> np.ndarray:
    """Inverse of :func:`encode_array`."""
    try:
        raw = base64.b64decode(encoded["data"])
        return np.frombuffer(raw, dtype=np.dtype(encoded["dtype"])).reshape(encoded["shape"]).copy()
    except (KeyError, TypeError, ValueError) as exc:
        raise RecordingFormatError(f"malformed encoded array: {exc}") from exc


def _vector(values: np.ndarray) -> list[float]:
    return np.asarray(values, dtype=np.float64).tolist()


def _transform(parent: str, child: str, pose: np.ndarray, stamp: dict[str, int]) -> dict[str, Any]:
    fox = foxglove_pose(pose)
    return {"timestamp": stamp, "parent_frame_id": parent, "child_frame_id": child,
            "translation": fox["position"], "rotation": fox["orientation"]}


def encode_step(step: StepRecord) -> list[tuple[str, bytes]]:
    """The messages of one step as ``(topic, data)``, the ``tandem.Step`` message last.

    Readers rely on that order: a step's point cloud and env state precede its step message,
    and all of them share the step's ``episode_step`` as MCAP sequence number.
    """
    stamp = foxglove_time(step.wall_time_ns)
    messages: list[tuple[str, bytes]] = []
    if step.points is not None:
        points = np.ascontiguousarray(step.points, dtype=np.float32)
        messages.append((TOPIC_POINTS, _dumps({
            "timestamp": stamp,
            "frame_id": BASE_FRAME,
            "pose": foxglove_pose(np.array([0, 0, 0, 1, 0, 0, 0], dtype=np.float64)),
            "point_stride": 12,
            "fields": [{"name": axis, "offset": 4 * i, "type": FOXGLOVE_FLOAT32}
                       for i, axis in enumerate("xyz")],
            "data": base64.b64encode(points.tobytes()).decode("ascii"),
        })))
    if step.env_state is not None:
        messages.append((TOPIC_ENV_STATE, encode_env_state(step.episode_step, step.env_state,
                                                           final=False)))
    transforms = [_transform(BASE_FRAME, EE_FRAME, step.ee_pose, stamp)]
    transforms += [_transform(BASE_FRAME, OBJECT_FRAME_PREFIX + name, pose, stamp)
                   for name, pose in step.object_poses.items()]
    messages.append((TOPIC_TF, _dumps({"transforms": transforms})))
    messages.append((TOPIC_EE_POSE, _dumps({"timestamp": stamp, "frame_id": BASE_FRAME,
                                            "pose": foxglove_pose(step.ee_pose)})))
    messages.append((TOPIC_STEP, _dumps({
        "episode_step": step.episode_step,
        "sim_time": float(step.sim_time),
        "wall_time_ns": step.wall_time_ns,
        "control_source": step.control_source,
        "arm_source": step.part_sources[0],
        "hand_source": step.part_sources[1],
        "trigger": step.trigger,
        "intervention": is_intervention(step.control_source),
        "operator_seq": step.operator_seq,
        "operator_client_time": step.operator_client_time,
        "operator_input": step.operator_input,
        "action": _vector(step.action),
        "policy_proposal": None if step.policy_proposal is None else _vector(step.policy_proposal),
        "switch_prob": None if step.switch_prob is None else float(step.switch_prob),
        "policy_version": step.policy_version,
        "switcher_version": step.switcher_version,
        "hand_reason": step.hand_reason,
        "policy_uncertainty": (None if step.policy_uncertainty is None
                               else float(step.policy_uncertainty)),
        "latency_ms": None if step.latency_ms is None else float(step.latency_ms),
        "qpos": _vector(step.qpos),
        "qvel": _vector(step.qvel),
        "ee_pose": _vector(step.ee_pose),
        "object_poses": {name: _vector(pose) for name, pose in step.object_poses.items()},
        "has_points": step.points is not None,
        "has_env_state": step.env_state is not None,
    })))
    return messages


def encode_env_state(episode_step: int, env_state: dict[str, np.ndarray], *, final: bool) -> bytes:
    """A ``tandem.EnvState`` message. ``final`` marks the state after the last action."""
    return _dumps({"episode_step": episode_step, "final": final,
                   "arrays": {key: encode_array(np.asarray(value))
                              for key, value in env_state.items()}})


def decode_env_state(data: bytes) -> tuple[int, bool, dict[str, np.ndarray]]:
    """``(episode_step, final, arrays)`` of a ``tandem.EnvState`` message."""
    obj = _loads(data, "env state")
    try:
        return (int(obj["episode_step"]), bool(obj["final"]),
                {key: decode_array(value) for key, value in obj["arrays"].items()})
    except (KeyError, TypeError, AttributeError) as exc:
        raise RecordingFormatError(f"malformed env state message: {exc}") from exc


def decode_points(data: bytes) -> np.ndarray:
    """The (N, 3) float32 points of a ``foxglove.PointCloud`` message written by Tandem."""
    obj = _loads(data, "point cloud")
    try:
        if obj["point_stride"] != 12:
            raise RecordingFormatError(f"unexpected point stride {obj['point_stride']}")
        raw = base64.b64decode(obj["data"])
        return np.frombuffer(raw, dtype=np.float32).reshape(-1, 3).copy()
    except (KeyError, TypeError, ValueError) as exc:
        raise RecordingFormatError(f"malformed point cloud message: {exc}") from exc


def decode_step(data: bytes, points: np.ndarray | None,
                env_state: dict[str, np.ndarray] | None) -> StepRecord:
    """A ``StepRecord`` from its ``tandem.Step`` message and its decoded companions."""
    obj = _loads(data, "step")
    try:
        proposal = obj["policy_proposal"]
        return StepRecord(
            episode_step=int(obj["episode_step"]),
            sim_time=float(obj["sim_time"]),
            wall_time_ns=int(obj["wall_time_ns"]),
            control_source=obj["control_source"],
            trigger=obj["trigger"],
            operator_seq=obj["operator_seq"],
            operator_client_time=obj["operator_client_time"],
            operator_input=obj["operator_input"],
            action=np.asarray(obj["action"], dtype=np.float64),
            policy_proposal=None if proposal is None else np.asarray(proposal, dtype=np.float64),
            switch_prob=obj["switch_prob"],
            policy_version=obj["policy_version"],
            switcher_version=obj["switcher_version"],
            latency_ms=obj["latency_ms"],
            qpos=np.asarray(obj["qpos"], dtype=np.float64),
            qvel=np.asarray(obj["qvel"], dtype=np.float64),
            ee_pose=np.asarray(obj["ee_pose"], dtype=np.float64),
            object_poses={name: np.asarray(pose, dtype=np.float64)
                          for name, pose in obj["object_poses"].items()},
            points=points,
            env_state=env_state,
            # Absent in files written before per-part provenance: the overall source then.
            arm_source=obj.get("arm_source") or obj["control_source"],
            hand_source=obj.get("hand_source") or obj["control_source"],
            hand_reason=obj.get("hand_reason"),  # absent before the copilot: nothing held
            policy_uncertainty=obj.get("policy_uncertainty"),  # absent before: not recorded
        )
    except (KeyError, TypeError, AttributeError) as exc:
        raise RecordingFormatError(f"malformed step message: {exc}") from exc


def encode_event(event: EpisodeEvent) -> bytes:
    """A ``tandem.Event`` message."""
    return _dumps({"kind": event.kind, "episode_step": event.episode_step,
                   "wall_time_ns": event.wall_time_ns, "payload": event.payload})


def decode_event(data: bytes) -> EpisodeEvent:
    """Inverse of :func:`encode_event`."""
    obj = _loads(data, "event")
    try:
        return EpisodeEvent(kind=obj["kind"], episode_step=int(obj["episode_step"]),
                            wall_time_ns=int(obj["wall_time_ns"]), payload=dict(obj["payload"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise RecordingFormatError(f"malformed event message: {exc}") from exc
