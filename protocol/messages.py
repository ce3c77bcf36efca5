"""Wire messages. Field names and meanings are documented in ``docs/protocol.md``.

Conventions:
- Poses are ``Pose(p=[x, y, z] metres, q=[w, x, y, z] unit quaternion)``.
- ``seq`` is a per-connection counter the sender increments for every message it sends.
- ``t`` is the sender's clock in seconds (any epoch, monotonic preferred); the receiver only ever
  differences it against values it echoed back, so clocks need not be synchronised.
- Every float must be finite; NaN/inf are rejected at decode time.

Types are strict on the wire: `protocol.decode` validates in pydantic's strict mode, so a wrong
JSON type is ``invalid`` and never coerced (``"seq": "5"``, ``"grip": true``, ``"binary": 1``,
``"seq": 5.0`` are all refused; an integer where a float is expected is fine, JSON has one number
type). Building a message in Python stays lax (``Pose(p=np.zeros(3).tolist())``, an enum's value
as a string): what `encode` writes is always of the declared types.
"""

from __future__ import annotations

import math
from enum import StrEnum
from typing import Annotated, Any, Literal, TypeVar, get_args

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, TypeAdapter, field_validator

from protocol.hand import NUM_HAND_KEYPOINTS
from protocol.limits import MAX_BUTTON_NAME_CHARS, MAX_EPISODE_INDEX, MAX_REWIND_S, MAX_SEQ
from protocol.vocabulary import ControlSource, HandPhase

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Quat = Annotated[list[float], Field(min_length=4, max_length=4)]
Seq = Annotated[int, Field(ge=0, le=MAX_SEQ)]
"""A per-connection sequence number (and the ``echo_seq``/``ref_seq`` that refer to one)."""

_E = TypeVar("_E", bound=StrEnum)


def _enum_by_value(enum: type[_E]) -> BeforeValidator:
    """Accept an enum's string value in strict mode too (JSON can only carry the value); any other
    type still fails the strict enum check."""

    def convert(value: object) -> object:
        if type(value) is not str:
            return value
        try:
            return enum(value)
        except ValueError:
            choices = ", ".join(repr(member.value) for member in enum)
            raise ValueError(f"Input should be one of {choices}") from None

    return BeforeValidator(convert)


class _Message(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class Pose(_Message):
    p: Vec3
    q: Quat = [1.0, 0.0, 0.0, 0.0]

    @field_validator("q")
    @classmethod
    def _unit_quaternion(cls, q: list[float]) -> list[float]:
        norm = math.sqrt(sum(c * c for c in q))
        # Devices send float32 quaternions; renormalise small drift, refuse garbage.
        if not 0.9 < norm < 1.1:
            raise ValueError(f"quaternion norm {norm:.3f} is not ~1")
        return [c / norm for c in q]


ControlSourceField = Annotated[ControlSource, _enum_by_value(ControlSource)]
HandPhaseField = Annotated[HandPhase, _enum_by_value(HandPhase)]


class IntentKind(StrEnum):
    CLUTCH_ENGAGE = "clutch_engage"
    CLUTCH_RELEASE = "clutch_release"
    REQUEST_GRASP = "request_grasp"
    TAKE_OVER = "take_over"
    HAND_BACK = "hand_back"
    RESET = "reset"
    MARK_SUCCESS = "mark_success"
    MARK_FAILURE = "mark_failure"
    END_EPISODE = "end_episode"


IntentKindField = Annotated[IntentKind, _enum_by_value(IntentKind)]


# --------------------------------------------------------------------------- operator -> server


class Hello(_Message):
    """First message on every connection. ``token`` may instead come in an Authorization header."""

    type: Literal["hello"] = "hello"
    v: int
    seq: Seq
    t: float
    session_id: str = Field(min_length=1, max_length=64)
    token: str | None = Field(default=None, max_length=256)
    resume_token: str | None = Field(default=None, max_length=256)
    client: str = Field(default="unknown", max_length=128)
    binary: bool = False
    """Ask the server to send state in the compact binary encoding."""


class DeviceInfo(_Message):
    type: Literal["device"] = "device"
    seq: Seq
    t: float
    kind: Literal["vr_hand", "controller", "keyboard", "gamepad", "spacemouse", "replay", "sim"]
    frame: Literal["y_up", "z_up"] = "y_up"
    """Tracking-space convention: ``y_up`` = OpenXR/WebXR (+y up, -z forward); ``z_up`` = robotics
    (+z up, +x forward)."""
    handedness: Literal["left", "right"] = "right"
    model: str = Field(default="", max_length=128)
    rate_hz: float = Field(default=30.0, gt=0, le=1000)
    operator: str | None = Field(default=None, max_length=128)


class ControllerInput(_Message):
    """6-DoF controller sample: pose in the tracking frame, analogue trigger/grip and buttons."""

    type: Literal["controller"] = "controller"
    seq: Seq
    t: float
    pose: Pose
    trigger: float = Field(default=0.0, ge=0.0, le=1.0)
    grip: float = Field(default=0.0, ge=0.0, le=1.0)
    buttons: list[Annotated[str, Field(max_length=MAX_BUTTON_NAME_CHARS)]] = Field(
        default_factory=list, max_length=32)
    """Names of buttons currently held, e.g. ``["a", "thumbstick"]``."""


class HandInput(_Message):
    """Tracked hand sample: wrist pose in the tracking frame and 21 keypoints in the wrist frame."""

    type: Literal["hand"] = "hand"
    seq: Seq
    t: float
    wrist: Pose
    keypoints: Annotated[
        list[Vec3], Field(min_length=NUM_HAND_KEYPOINTS, max_length=NUM_HAND_KEYPOINTS)
    ]
    confidence: float = Field(default=1.0, ge=0.0, le=1.0)
    handedness: Literal["left", "right"] = "right"
    pinch: float | None = Field(default=None, ge=0.0, le=1.0)
    """Optional device-computed pinch strength; used as clutch by bridges that lack a button."""


class Intent(_Message):
    type: Literal["intent"] = "intent"
    seq: Seq
    t: float
    intent: IntentKindField
    source: Literal["button", "motion", "ui", "voice", "script"] = "button"


class Rewind(_Message):
    """Rewind the running episode `seconds` back and record again from there (docs/protocol.md,
    "Rewind"): the episode in progress ends ``rewound`` and a new one starts from the recorded
    environment state of that moment. `episode`, if given, must be the running one."""

    type: Literal["rewind"] = "rewind"
    seq: Seq
    t: float
    seconds: float = Field(gt=0.0, le=MAX_REWIND_S)
    episode: int | None = Field(default=None, ge=0, le=MAX_EPISODE_INDEX)


class Ping(_Message):
    type: Literal["ping"] = "ping"
    seq: Seq
    t: float


_ClientMessages = Hello | DeviceInfo | ControllerInput | HandInput | Intent | Rewind | Ping
ClientMessage = Annotated[_ClientMessages, Field(discriminator="type")]

# --------------------------------------------------------------------------- server -> operator


class Alignment(_Message):
    """How tracking-space motion maps to robot motion: ``delta_base = scale * R @ delta_tracking``.

    Sent so that clients can show (and simulated operators can use) the mapping a human learns by
    watching the robot move.
    """

    rotation: Annotated[list[float], Field(min_length=9, max_length=9)]
    """Row-major 3x3 rotation from the tracking frame to the robot base frame."""
    scale: float = Field(gt=0)


class Welcome(_Message):
    type: Literal["welcome"] = "welcome"
    v: int
    seq: Seq
    t: float
    session_id: str
    resume_token: str
    resumed: bool = False
    task: str
    robot: str
    mode: str
    control_hz: float
    state_hz: float
    joint_names: list[str]
    frames: dict[str, str]
    """Human-readable descriptions of the frames state is expressed in (``base`` etc.)."""
    limits: dict[str, float]
    alignment: Alignment
    episode: int | None = None


class ControlStatus(_Message):
    source: ControlSourceField
    trigger: str


class Timing(_Message):
    loop_overruns: int = Field(ge=0, le=2**32 - 1)
    input_age_ms: float | None = None
    """Age of the input applied this step, by server receive time."""
    latency_ms: float | None = None
    """Server receive -> actuation latency of the input applied this step."""


class HandStatus(_Message):
    """Who drives the hand when it is not the step's overall source (the copilot's hand policy),
    where its grasp is and how hard it grips: a release opens a hand that is ``holding``."""

    source: ControlSourceField
    phase: HandPhaseField
    grip_force: float = Field(ge=0.0)
    """N: the sum of the fingertip contact forces the hand policy sensed this step."""


class State(_Message):
    type: Literal["state"] = "state"
    seq: Seq
    t: float
    step: int = Field(ge=0, le=2**63 - 1)
    episode: int | None = Field(ge=0, le=2**31 - 1)
    sim_time: float
    qpos: list[float]
    ee_pose: Pose
    objects: dict[str, Pose]
    control: ControlStatus
    switch_prob: float | None = None
    hand: HandStatus | None = None
    """Set only while a hand policy drives the hand (``copilot``)."""
    clutch: bool = False
    timing: Timing
    echo_seq: Seq | None = None
    """``seq`` of the latest operator input applied at this step."""
    echo_t: float | None = None
    """That input's client ``t``, echoed so the client can compute its own round-trip time."""


class Event(_Message):
    type: Literal["event"] = "event"
    seq: Seq
    t: float
    kind: str
    step: int | None = None
    episode: int | None = None
    data: dict[str, Any] = Field(default_factory=dict)


class ErrorMessage(_Message):
    type: Literal["error"] = "error"
    seq: Seq
    t: float
    code: str
    message: str
    ref_seq: Seq | None = None
    """``seq`` of the offending message when it could be read."""
    fatal: bool = False


class Pong(_Message):
    type: Literal["pong"] = "pong"
    seq: Seq
    t: float
    echo_seq: Seq
    echo_t: float


_ServerMessages = Welcome | State | Event | ErrorMessage | Pong
ServerMessage = Annotated[_ServerMessages, Field(discriminator="type")]

AnyMessage = Annotated[_ClientMessages | _ServerMessages, Field(discriminator="type")]

ANY_MESSAGE: TypeAdapter[Any] = TypeAdapter(AnyMessage)
CLIENT_MESSAGE: TypeAdapter[Any] = TypeAdapter(ClientMessage)
SERVER_MESSAGE: TypeAdapter[Any] = TypeAdapter(ServerMessage)


def _type_names(union: object) -> frozenset[str]:
    """The ``type`` tags of a union's models, read from the models themselves (so that adding a
    message to a union is the only step)."""
    models: tuple[type[_Message], ...] = get_args(union)
    return frozenset(str(model.model_fields["type"].default) for model in models)


CLIENT_MESSAGE_TYPES: frozenset[str] = _type_names(_ClientMessages)
"""The ``type`` of every message an operator may send."""
SERVER_MESSAGE_TYPES: frozenset[str] = _type_names(_ServerMessages)
"""The ``type`` of every message the server sends."""
MESSAGE_TYPES: frozenset[str] = CLIENT_MESSAGE_TYPES | SERVER_MESSAGE_TYPES
