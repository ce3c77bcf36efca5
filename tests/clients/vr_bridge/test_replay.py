"""Replay timing on a virtual clock: messages go out at their recorded offsets."""

from __future__ import annotations

import asyncio

import pytest

from clients.vr_bridge.recording import HandRecording, RecordingHeader
from clients.vr_bridge.replay import ReplayOptions, replay
from protocol import HandInput, Intent, IntentKind, Pose

KEYPOINTS = [[0.0, 0.0, 0.01 * i] for i in range(21)]


def _recording(times: list[float]) -> HandRecording:
    messages = [HandInput(seq=i + 1, t=t, wrist=Pose(p=[0, 1, -0.01 * i]), keypoints=KEYPOINTS)
                for i, t in enumerate(times)]
    return HandRecording(RecordingHeader(), tuple(messages))


class VirtualClock:
    """Time that passes only when the replay sleeps (plus an optional overshoot per sleep)."""

    def __init__(self, overshoot: float = 0.0) -> None:
        self.now = 100.0
        self.overshoot = overshoot

    def __call__(self) -> float:
        return self.now

    async def sleep(self, seconds: float) -> None:
        self.now += seconds + self.overshoot


def _run(recording: HandRecording, options: ReplayOptions, clock: VirtualClock,
         accept: bool = True) -> tuple[list[float], object]:
    sent_at: list[float] = []

    async def send(message: object) -> bool:
        sent_at.append(clock.now)
        return accept

    stats = asyncio.run(replay(recording, send, options, clock=clock, sleep=clock.sleep))
    return sent_at, stats


def test_messages_go_out_at_their_recorded_offsets() -> None:
    clock = VirtualClock()
    sent_at, stats = _run(_recording([5.0, 5.1, 5.35, 6.0]), ReplayOptions(), clock)
    assert [t - 100.0 for t in sent_at] == pytest.approx([0.0, 0.1, 0.35, 1.0])
    assert stats.sent == 4 and stats.late == 0 and stats.duration_s == pytest.approx(1.0)


def test_speed_and_loops() -> None:
    clock = VirtualClock()
    sent_at, stats = _run(_recording([0.0, 0.2, 0.4]), ReplayOptions(speed=2.0, loops=2), clock)
    assert [t - 100.0 for t in sent_at] == pytest.approx([0.0, 0.1, 0.2, 0.2, 0.3, 0.4])
    assert stats.sent == 6


def test_lateness_is_counted_and_does_not_accumulate() -> None:
    clock = VirtualClock(overshoot=0.08)  # every sleep wakes 80 ms late
    sent_at, stats = _run(_recording([0.0, 0.5, 1.0, 1.5]), ReplayOptions(max_lateness_s=0.05),
                          clock)
    # Absolute deadlines: each message is 80 ms late, never 160 or 240.
    assert [t - 100.0 for t in sent_at] == pytest.approx([0.0, 0.58, 1.08, 1.58])
    assert stats.late == 3 and stats.max_lateness_s == pytest.approx(0.08)


def test_dropped_samples_are_counted_and_bad_options_refused() -> None:
    _, stats = _run(_recording([0.0, 0.1]), ReplayOptions(), VirtualClock(), accept=False)
    assert stats.dropped == 2 and stats.sent == 0
    with pytest.raises(ValueError):
        _run(_recording([0.0]), ReplayOptions(speed=0.0), VirtualClock())


def test_intents_replay_in_order_with_hands() -> None:
    clock = VirtualClock()
    intent = Intent(seq=1, t=0.0, intent=IntentKind.CLUTCH_ENGAGE, source="motion")
    hands = _recording([0.0, 0.05]).messages
    recording = HandRecording(RecordingHeader(), (intent, *hands))
    order: list[str] = []

    async def send(message: object) -> bool:
        order.append(message.type)  # type: ignore[attr-defined]
        return True

    asyncio.run(replay(recording, send, clock=clock, sleep=clock.sleep))
    assert order == ["intent", "hand", "hand"]
