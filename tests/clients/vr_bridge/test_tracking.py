"""What a Vision Pro streams when no hand is tracked, and what the bridge makes of it: the
start-up identity frames and a hand that left the view (its last pose repeated) never move the
robot or close the hand; they send nothing or confidence 0, so the server holds."""

from __future__ import annotations

import asyncio
import time

import numpy as np
import pytest

from clients.vr_bridge.avp_source import AvpStreamSource
from clients.vr_bridge.runtime import stream_hands
from clients.vr_bridge.tracking import LOST_AFTER_S, HandTracking, hand_seen
from protocol import HandInput, Intent, IntentKind
from tests.clients.vr_bridge.synthetic import TrackingStreamerFeed, identity_frame

RATE_HZ = 60.0
TICK_S = 1.0 / RATE_HZ
MIN_CONFIDENCE = 0.3  # the server holds below this (docs/protocol.md, hand.confidence)


def _stream(feed: TrackingStreamerFeed, duration_s: float) -> list[tuple[float, object]]:
    """Everything `stream_hands` sends for `duration_s`, with when it was sent (s after start)."""
    source = AvpStreamSource("127.0.0.1")
    source.attach(feed)
    sent: list[tuple[float, object]] = []

    async def send(message: object) -> bool:
        sent.append((time.monotonic() - feed.start, message))
        return True

    asyncio.run(stream_hands(source, send, rate_hz=RATE_HZ, max_duration_s=duration_s))
    return sent


def test_start_up_identity_frames_send_nothing_and_never_engage_the_clutch() -> None:
    assert not hand_seen(identity_frame(), "right") and not hand_seen(identity_frame(), "left")
    sent = _stream(TrackingStreamerFeed(time.monotonic, appears_at=60.0), 0.3)
    assert sent == []  # no sample at the origin, no clutch_engage from a 0 m "pinch"


def test_the_first_tracked_frame_after_start_up_is_sent_tracked() -> None:
    sent = _stream(TrackingStreamerFeed(time.monotonic, appears_at=0.15), 0.4)
    hands = [(t, m) for t, m in sent if isinstance(m, HandInput)]
    assert hands and hands[0][0] >= 0.15 - TICK_S
    assert all(m.confidence == 1.0 for _, m in hands)
    assert not [m for _, m in sent if isinstance(m, Intent)]  # the left hand is open
    assert hands[0][1].wrist.p[1] == pytest.approx(1.0, abs=0.01)  # where the hand is, not 0


def test_a_hand_that_left_the_view_goes_to_confidence_zero_within_the_lost_delay() -> None:
    vanish = 0.3
    sent = _stream(TrackingStreamerFeed(time.monotonic, vanishes_at=vanish), 0.7)
    hands = [(t, m) for t, m in sent if isinstance(m, HandInput)]
    tracked = [t for t, m in hands if m.confidence >= MIN_CONFIDENCE]
    lost = [(t, m) for t, m in hands if m.confidence < MIN_CONFIDENCE]
    assert tracked and max(tracked) <= vanish + LOST_AFTER_S + 2 * TICK_S
    assert lost and lost[0][0] <= vanish + LOST_AFTER_S + 2 * TICK_S
    assert all(m.confidence == 0.0 and m.pinch is None for _, m in lost)
    # Said on every tick, so the server hears "tracking lost", not silence (stale input).
    gaps = np.diff([t for t, _ in lost])
    assert len(lost) >= 10 and gaps.max() < 4 * TICK_S
    last_tracked = next(m for t, m in reversed(hands) if m.confidence >= MIN_CONFIDENCE)
    assert lost[-1][1].wrist == last_tracked.wrist  # holds where the hand was last seen


def test_losing_the_clutch_hand_while_pinching_releases_the_clutch() -> None:
    feed = TrackingStreamerFeed(time.monotonic, left_pinch_from=0.1, left_vanishes_at=0.3)
    sent = _stream(feed, 0.6)
    intents = [(t, m.intent) for t, m in sent if isinstance(m, Intent)]
    assert [kind for _, kind in intents] == [IntentKind.CLUTCH_ENGAGE, IntentKind.CLUTCH_RELEASE]
    assert intents[1][0] <= 0.3 + LOST_AFTER_S + 2 * TICK_S


def test_tracking_judges_each_hand_by_its_own_matrices() -> None:
    now = [0.0]
    tracking = HandTracking(lost_after_s=0.1, clock=lambda: now[0])
    frame = identity_frame()
    assert tracking.update(frame) == {"right": "unseen", "left": "unseen"}
    feed = TrackingStreamerFeed(lambda: now[0], vanishes_at=0.05)
    for step in range(30):  # 10 ms apart, like the app's gRPC updates
        now[0] = step * 0.01
        states = tracking.update(feed.latest)
        # One frame is no evidence of a hand: tracked from the first change (the next ARKit
        # update, at 90 Hz; the app repeats a pose until then).
        if step < 2:
            assert states == {"right": "unseen", "left": "unseen"}, step
            continue
        if now[0] < 0.05 + 0.1:
            assert states["right"] == "tracked", now[0]
        elif now[0] > 0.05 + 0.1 + 0.012:
            assert states["right"] == "lost", now[0]
        assert states["left"] == "tracked"


def test_a_hand_already_lost_when_the_bridge_starts_is_never_sent_tracked() -> None:
    # The hand left the view before the bridge started: the app repeats its last pose.
    feed = TrackingStreamerFeed(time.monotonic, vanishes_at=0.0, left_vanishes_at=0.0,
                                left_pinch_from=0.0)
    assert _stream(feed, 0.4) == []  # no pose, and the stale left pinch engages nothing
