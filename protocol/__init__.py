"""Tandem's operator wire protocol: messages, limits, close codes, the one codec, and the
vocabulary (statuses, control sources, triggers, event kinds) every package shares.

Depends on the standard library, pydantic and numpy only, so every client (bridges, the browser
page's server side, simulated operators) can use it without pulling the simulator in.
"""

from protocol.codec import decode, encode, encode_binary, encode_json
from protocol.errors import (
    DecodeError,
    MessageTooLarge,
    ProtocolError,
    UnknownMessageType,
    ValidationFailed,
)
from protocol.limits import CloseCode, Limits
from protocol.messages import (
    Alignment,
    ClientMessage,
    ControllerInput,
    DeviceInfo,
    ErrorMessage,
    Event,
    HandInput,
    HandStatus,
    Hello,
    Intent,
    IntentKind,
    Ping,
    Pong,
    Pose,
    Rewind,
    ServerMessage,
    State,
    Welcome,
)
from protocol.version import PROTOCOL_VERSION, SUPPORTED_VERSIONS
from protocol.vocabulary import (
    ControlSource,
    EpisodeOutcome,
    EpisodeStatus,
    EventKind,
    SessionStatus,
    TakeoverMethod,
    TrainingRunStatus,
    Trigger,
    TriggerKind,
)

__all__ = [
    "PROTOCOL_VERSION",
    "SUPPORTED_VERSIONS",
    "Alignment",
    "ClientMessage",
    "CloseCode",
    "ControlSource",
    "ControllerInput",
    "DecodeError",
    "DeviceInfo",
    "EpisodeOutcome",
    "EpisodeStatus",
    "ErrorMessage",
    "Event",
    "EventKind",
    "HandInput",
    "HandStatus",
    "Hello",
    "Intent",
    "IntentKind",
    "Limits",
    "MessageTooLarge",
    "Ping",
    "Pong",
    "Pose",
    "Rewind",
    "ProtocolError",
    "ServerMessage",
    "SessionStatus",
    "State",
    "TakeoverMethod",
    "TrainingRunStatus",
    "Trigger",
    "TriggerKind",
    "UnknownMessageType",
    "ValidationFailed",
    "Welcome",
    "decode",
    "encode",
    "encode_binary",
    "encode_json",
]
