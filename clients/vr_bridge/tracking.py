"""Is a hand in an avp_stream frame tracked? avp_stream has no tracked flag, so it is judged from
the matrices themselves.

What the Tracking Streamer app streams (read from its ``AppModel.swift`` and avp_stream 2.51's
``streamer.py``): a fixed-rate (100 Hz) copy of what it last wrote for each hand. Before ARKit
first reports a hand, that is the identity matrix for the wrist and every joint (so the wrist sits
at the origin and the "pinch distance" of two coincident joints is 0 m: a closed pinch); after a
hand leaves the view, it is that hand's last matrices, repeated bit for bit. A tracked hand is
never bit-identical for long: ARKit reports it at 90 Hz (30 Hz on visionOS 1) with sub-millimetre
noise even when held still.

So a hand is

- ``unseen`` while its wrist and joints are all identity (the app's start-up placeholder), and
  until its matrices have changed once since the bridge started reading (a hand that was lost
  before the bridge started repeats its last pose, which is no evidence of a hand);
- ``lost`` once its matrices have not changed for `LOST_AFTER_S`, which also covers a stream
  that stopped (avp_stream then keeps its last frame);
- ``tracked`` otherwise.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any, Literal

import numpy as np

from clients.vr_bridge.hand_sample import Handedness

TrackingState = Literal["unseen", "tracked", "lost"]
LOST_AFTER_S = 0.1
"""Unchanged matrices for this long mean the hand is gone: 9 ARKit updates at 90 Hz (3 at
visionOS 1's 30 Hz), and short enough that the server hears "tracking lost" well within 200 ms."""
HANDS: tuple[Handedness, Handedness] = ("right", "left")


def _matrices(frame: Mapping[str, Any], hand: Handedness) -> tuple[np.ndarray, np.ndarray]:
    wrist = np.asarray(frame.get(f"{hand}_wrist"), dtype=np.float64)
    fingers = np.asarray(frame.get(f"{hand}_fingers"), dtype=np.float64)
    return wrist, fingers


def hand_seen(frame: Mapping[str, Any], hand: Handedness) -> bool:
    """False for the app's start-up placeholder: every joint the identity, and the wrist the
    identity in the app's frame (avp_stream premultiplies its axis change, so compare without
    it: the rotation part is then a pure axis permutation and the translation is zero)."""
    wrist, fingers = _matrices(frame, hand)
    if fingers.ndim != 3 or fingers.shape[1:] != (4, 4):
        return True  # not the placeholder; `avp_hand` says what is wrong with it
    joints_identity = bool(np.allclose(fingers, np.eye(4), atol=1e-9))
    wrist_at_origin = wrist.size == 16 and bool(np.allclose(wrist.reshape(4, 4)[:3, 3], 0.0,
                                                            atol=1e-9))
    return not (joints_identity and wrist_at_origin)


class HandTracking:
    """Per-hand tracking state over successive frames (call `update` with each frame read)."""

    def __init__(self, *, lost_after_s: float = LOST_AFTER_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if lost_after_s <= 0:
            raise ValueError(f"lost_after_s must be > 0, got {lost_after_s}")
        self.lost_after_s = lost_after_s
        self.clock = clock
        self._last: dict[str, bytes] = {}
        self._changed_at: dict[str, float] = {}

    def update(self, frame: Mapping[str, Any]) -> dict[Handedness, TrackingState]:
        now = self.clock()
        return {hand: self._judge(frame, hand, now) for hand in HANDS}

    def _judge(self, frame: Mapping[str, Any], hand: Handedness, now: float) -> TrackingState:
        if not hand_seen(frame, hand):
            self._last.pop(hand, None)
            self._changed_at.pop(hand, None)
            return "unseen"
        wrist, fingers = _matrices(frame, hand)
        # Bit-exact comparison on purpose: the app repeats its last matrices exactly, while a
        # tracked hand's float noise changes them at every ARKit update.
        fingerprint = wrist.tobytes() + fingers.tobytes()
        previous = self._last.get(hand)
        self._last[hand] = fingerprint
        if previous != fingerprint:
            if previous is None:
                return "unseen"  # one frame says nothing yet: wait for it to change
            self._changed_at[hand] = now
            return "tracked"
        if hand not in self._changed_at:
            return "unseen"
        return "lost" if now - self._changed_at[hand] >= self.lost_after_s else "tracked"
