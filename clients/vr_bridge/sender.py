"""`MessageSender`: hand a protocol message to a `SessionClient` (which re-stamps seq and t),
optionally also writing it to a recording. Replay and live sources send through it."""

from __future__ import annotations

from typing import Protocol

from clients.session import SessionClient
from clients.vr_bridge.hand_sample import HandSample
from clients.vr_bridge.recording import RecordedMessage, RecordingWriter
from protocol import ControllerInput, HandInput, Intent, IntentKind, Pose


class Send(Protocol):
    async def __call__(self, message: RecordedMessage) -> bool: ...


def hand_message(sample: HandSample, *, seq: int, t: float) -> HandInput:
    return HandInput(seq=seq, t=t, wrist=Pose(p=list(sample.wrist_position),
                                              q=list(sample.wrist_quaternion)),
                     keypoints=[list(k) for k in sample.keypoints], confidence=sample.confidence,
                     handedness=sample.handedness, pinch=sample.pinch)


def intent_message(intent: IntentKind, *, seq: int, t: float, source: str = "motion") -> Intent:
    return Intent(seq=seq, t=t, intent=intent, source=source)  # type: ignore[arg-type]


class MessageSender:
    """Sends recorded-format messages on `client`; returns whether a stream sample went out
    (``False`` when it was dropped while the client reconnects)."""

    def __init__(self, client: SessionClient, recorder: RecordingWriter | None = None) -> None:
        self.client = client
        self.recorder = recorder

    async def __call__(self, message: RecordedMessage) -> bool:
        if self.recorder is not None:
            self.recorder.write(message)
        if isinstance(message, HandInput):
            seq = await self.client.send_hand(
                (message.wrist.p, message.wrist.q), message.keypoints,
                confidence=message.confidence, handedness=message.handedness,
                pinch=message.pinch)
            return seq is not None
        if isinstance(message, ControllerInput):
            seq = await self.client.send_controller(
                (message.pose.p, message.pose.q), trigger=message.trigger, grip=message.grip,
                buttons=message.buttons)
            return seq is not None
        await self.client.send_intent(message.intent, source=message.source)
        return True
