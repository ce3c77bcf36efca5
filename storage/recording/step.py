"""What one recorded episode is made of: its metadata, its steps and its events.

A ``StepRecord`` pairs the observation the controller acted on (``qpos``, ``qvel``, poses, points,
``env_state``: all taken *before* the action) with the action applied at that step and who chose
it. This is the (o_t, a_t) pairing that behaviour cloning and DAgger train on. The state after the
last action is handed to :meth:`EpisodeRecorder.close` so that replay has all T+1 states.

Ownership: once a ``StepRecord`` is handed to the recorder its arrays and dicts belong to the
recorder (it encodes them later, on its own thread); do not mutate them afterwards.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from protocol.vocabulary import (
    EVENT_KIND_PATTERN,
    ControlSource,
    EpisodeOutcome,
    is_recorded_trigger,
)
from storage.recording.errors import InvalidRecordError

# The recordings speak protocol.vocabulary, as the wire and the index do, so rows and files agree.
#: Control sources of the provenance contract (`ControlSource`'s values).
CONTROL_SOURCES: frozenset[str] = frozenset(source.value for source in ControlSource)
#: How an episode ended (`EpisodeOutcome`'s values; a file never says ``running``).
OUTCOMES: frozenset[str] = frozenset(outcome.value for outcome in EpisodeOutcome)


def is_valid_control_source(source: str) -> bool:
    """Whether ``source`` is one of the documented control sources."""
    return isinstance(source, str) and source in CONTROL_SOURCES


def is_valid_trigger(trigger: str) -> bool:
    """Whether ``trigger`` follows ``manual | switcher | failure:<reason> | takeover:<how>``."""
    return is_recorded_trigger(trigger)


def is_valid_event_kind(kind: str) -> bool:
    """Whether ``kind`` is a short lower-case identifier (an `EventKind` such as ``control``,
    or another: ``takeover``...)."""
    return isinstance(kind, str) and bool(EVENT_KIND_PATTERN.fullmatch(kind))


def is_intervention(control_source: str) -> bool:
    """True where a human chose the action (LeRobot's single ``intervention`` bit)."""
    return control_source == ControlSource.HUMAN or control_source.startswith("human:")


@dataclass
class StepRecord:
    """One control step, with full provenance. Arrays are in the robot base frame.

    ``control_source`` is who held the robot's authority at the step (the arbiter's source,
    what the wire's ``state.control`` says); ``arm_source`` and ``hand_source`` are who produced
    each part's command (the copilot: ``human`` arm, ``policy:hand`` hand, overall ``human``).
    None means the overall source, whatever it is when the step is written (`part_sources`
    resolves it): the file always names all three, and a file written before the part sources
    existed reads back with both parts under the overall source.

    ``hand_reason`` is set on a step where the hand policy could not use the hand's sensing (a
    simulator glitch: non-finite or absurd fingertip forces) and held its last command: why.

    ``policy_uncertainty`` is the task policy's per-step uncertainty (its ensemble's
    disagreement) on every step of an autonomy episode where it was finite: what the
    ``uncertain`` detector judged, beside the proposal it belongs to. None elsewhere.
    """

    episode_step: int
    sim_time: float
    wall_time_ns: int
    control_source: str
    trigger: str
    operator_seq: int | None
    operator_client_time: float | None
    operator_input: dict[str, Any] | None
    action: np.ndarray
    policy_proposal: np.ndarray | None
    switch_prob: float | None
    policy_version: str | None
    switcher_version: str | None
    latency_ms: float | None
    qpos: np.ndarray
    qvel: np.ndarray
    ee_pose: np.ndarray
    object_poses: dict[str, np.ndarray]
    points: np.ndarray | None
    env_state: dict[str, np.ndarray] | None = None
    arm_source: str | None = None
    hand_source: str | None = None
    hand_reason: str | None = None
    policy_uncertainty: float | None = None

    @property
    def part_sources(self) -> tuple[str, str]:
        """``(arm_source, hand_source)``, a None resolved to the overall source."""
        return (self.arm_source or self.control_source, self.hand_source or self.control_source)

    def __post_init__(self) -> None:
        # Cheap shape/domain checks only: this runs on the control loop's thread.
        if isinstance(self.episode_step, bool) or not isinstance(self.episode_step, int):
            raise InvalidRecordError(f"episode_step must be an int, got {self.episode_step!r}")
        if self.episode_step < 0:
            raise InvalidRecordError(f"episode_step must be >= 0, got {self.episode_step}")
        if not isinstance(self.wall_time_ns, int) or self.wall_time_ns < 0:
            raise InvalidRecordError("wall_time_ns must be a non-negative int ns timestamp")
        if not is_valid_control_source(self.control_source):
            raise InvalidRecordError(f"unknown control_source {self.control_source!r}")
        for part, source in (("arm_source", self.arm_source), ("hand_source", self.hand_source)):
            if source is not None and not is_valid_control_source(source):
                raise InvalidRecordError(f"unknown {part} {source!r}")
        if not is_valid_trigger(self.trigger):
            raise InvalidRecordError(f"malformed trigger {self.trigger!r}")
        if self.hand_reason is not None and not isinstance(self.hand_reason, str):
            raise InvalidRecordError(f"hand_reason must be a str, got {self.hand_reason!r}")
        _require_vector("action", self.action)
        _require_vector("qpos", self.qpos)
        _require_vector("qvel", self.qvel)
        if np.shape(self.qvel) != np.shape(self.qpos):
            raise InvalidRecordError(
                f"qvel shape {np.shape(self.qvel)} differs from qpos shape {np.shape(self.qpos)}"
            )
        if self.policy_proposal is not None:
            _require_vector("policy_proposal", self.policy_proposal)
        _require_pose("ee_pose", self.ee_pose)
        if not isinstance(self.object_poses, dict):
            raise InvalidRecordError("object_poses must be a dict name -> (7,) pose")
        for name, pose in self.object_poses.items():
            if not isinstance(name, str) or not name:
                raise InvalidRecordError(f"object pose names must be non-empty str, got {name!r}")
            _require_pose(f"object_poses[{name!r}]", pose)
        if self.points is not None and (np.ndim(self.points) != 2 or np.shape(self.points)[1] != 3):
            raise InvalidRecordError(f"points must be (N, 3), got {np.shape(self.points)}")
        if self.policy_uncertainty is not None and not 0.0 <= self.policy_uncertainty < math.inf:
            raise InvalidRecordError(
                f"policy_uncertainty must be finite and >= 0, got {self.policy_uncertainty}")
        if self.switch_prob is not None and not 0.0 <= self.switch_prob <= 1.0:
            raise InvalidRecordError(f"switch_prob must lie in [0, 1], got {self.switch_prob}")
        if self.env_state is not None:
            if not isinstance(self.env_state, dict) or not self.env_state:
                raise InvalidRecordError("env_state must be a non-empty dict key -> array or None")
            for key in self.env_state:
                if not isinstance(key, str) or not key:
                    raise InvalidRecordError(f"env_state keys must be non-empty str, got {key!r}")


def _require_vector(name: str, value: object) -> None:
    if not isinstance(value, np.ndarray) or value.ndim != 1:
        raise InvalidRecordError(f"{name} must be a 1-D numpy array, got {type(value).__name__} "
                                 f"of shape {_shape(value)}")


def _require_pose(name: str, value: object) -> None:
    if not isinstance(value, np.ndarray) or value.shape != (7,):
        raise InvalidRecordError(
            f"{name} must be a (7,) array xyz + quaternion wxyz, got shape {_shape(value)}"
        )


def _shape(value: object) -> tuple[int, ...] | None:
    """The shape of what was passed, for the error message (None: not array-like at all)."""
    try:
        return tuple(np.shape(value))  # type: ignore[call-overload]
    except (TypeError, ValueError):
        return None


@dataclass
class EpisodeMeta:
    """Everything about an episode that does not change per step, and what replay needs.

    ``env_id``/``env_kwargs``/``control_mode``/``seed``/``reset_options`` reproduce the scene:
    ``gym.make(env_id, control_mode=control_mode, **env_kwargs).reset(seed=seed,
    options=reset_options)``. ``versions`` names the software and models in use (``tandem``,
    ``sim``, ``policy``, ``switcher``...).
    """

    episode_id: str
    session_id: str
    task: str
    env_id: str
    robot: str
    mode: str
    control_mode: str
    control_hz: float
    joint_names: list[str]
    seed: int | None = None
    reset_options: dict[str, Any] = field(default_factory=dict)
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    operator_id: str | None = None
    device: str | None = None
    versions: dict[str, str] = field(default_factory=dict)
    max_episode_steps: int | None = None
    env_state_every: int = 1
    started_at_ns: int = field(default_factory=time.time_ns)
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("episode_id", "session_id", "task", "env_id", "robot", "mode",
                     "control_mode"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value:
                raise InvalidRecordError(f"EpisodeMeta.{name} must be a non-empty str")
        if not self.control_hz > 0:
            raise InvalidRecordError(f"control_hz must be > 0, got {self.control_hz}")
        if not isinstance(self.joint_names, list) or not all(
            isinstance(n, str) for n in self.joint_names
        ):
            raise InvalidRecordError("joint_names must be a list of str")
        if self.env_state_every < 1:
            raise InvalidRecordError(f"env_state_every must be >= 1, got {self.env_state_every}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (what the recording stores)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EpisodeMeta:
        """Inverse of :meth:`to_dict`; unknown keys (from newer writers) go to ``extra``."""
        known = {f for f in cls.__dataclass_fields__}
        kwargs = {k: v for k, v in data.items() if k in known}
        unknown = {k: v for k, v in data.items() if k not in known}
        if unknown:
            kwargs["extra"] = {**kwargs.get("extra", {}), **unknown}
        try:
            return cls(**kwargs)
        except TypeError as exc:
            raise InvalidRecordError(f"episode metadata is incomplete: {exc}") from exc


@dataclass(frozen=True)
class EpisodeEvent:
    """Something that happened at a step: a control change, a takeover, a failure, a drop."""

    kind: str
    episode_step: int
    wall_time_ns: int
    payload: dict[str, Any]
