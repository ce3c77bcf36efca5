"""avp_stream-shaped frames built from a synthetic hand (test data, made here, not recorded)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from protocol.hand_layouts import LAYOUTS
from sim.teleop.synthetic_hand import synthetic_hand

# avp_stream's YUP2ZUP, written out from its definition (z_up = M @ y_up).
YUP2ZUP = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)


def rigid(rotvec: np.ndarray, translation: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    pose[:3, 3] = translation
    return pose


def visionos_fingers(closure: float, rng: np.random.Generator, n_joints: int = 25
                     ) -> np.ndarray:
    """(n, 4, 4) joint poses relative to the hand anchor: joint 0 (wrist) slightly off the
    anchor, the picked joints at a synthetic hand's keypoints, metacarpals between."""
    keypoints = synthetic_hand(closure)
    wrist = rigid(rng.normal(scale=0.2, size=3), rng.normal(scale=0.01, size=3))
    joints = np.tile(np.eye(4), (n_joints, 1, 1))
    for j in range(n_joints):
        joints[j, :3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    indices = LAYOUTS["visionos"].indices
    for k, j in enumerate(indices):
        joints[j, :3, 3] = wrist[:3, :3] @ keypoints[k] + wrist[:3, 3]
    for metacarpal, knuckle in ((5, 6), (10, 11), (15, 16), (20, 21)):
        joints[metacarpal, :3, 3] = 0.5 * (joints[0, :3, 3] + joints[knuckle, :3, 3])
    joints[0] = wrist
    return joints


def avp_frame(anchor_y_up: np.ndarray, fingers: np.ndarray, pinch_m: float = 0.08,
              left_pinch_m: float = 0.08) -> dict[str, np.ndarray | float]:
    """What ``VisionProStreamer.latest`` holds for a right hand at `anchor_y_up` (visionOS's
    world frame) with `fingers` relative to it; the left hand mirrors it a little aside."""
    left_anchor = anchor_y_up.copy()
    left_anchor[0, 3] -= 0.3
    return {
        "right_wrist": (YUP2ZUP @ anchor_y_up)[None],
        "right_fingers": fingers,
        "left_wrist": (YUP2ZUP @ left_anchor)[None],
        "left_fingers": fingers,
        "head": (YUP2ZUP @ rigid(np.zeros(3), np.array([0.0, 1.6, 0.0])))[None],
        "right_pinch_distance": pinch_m,
        "left_pinch_distance": left_pinch_m,
    }


def identity_frame() -> dict[str, np.ndarray | float]:
    """``VisionProStreamer.latest`` before the Tracking Streamer app has seen either hand: the app
    starts from identity matrices for both wrists, every joint and the head (its AppModel.swift
    initialises them so and streams them until ARKit reports a hand); avp_stream 2.51
    premultiplies its YUP2ZUP onto the wrists and the head, and its pinch distance of two
    coincident joints is 0 m."""
    joints = np.tile(np.eye(4), (25, 1, 1))
    return {"right_wrist": YUP2ZUP[None].copy(), "right_fingers": joints,
            "left_wrist": YUP2ZUP[None].copy(), "left_fingers": joints.copy(),
            "head": YUP2ZUP[None].copy(), "right_pinch_distance": 0.0,
            "left_pinch_distance": 0.0}


class TrackingStreamerFeed:
    """What ``VisionProStreamer.latest`` holds over time (the only thing the bridge reads of the
    streamer), as avp_stream 2.51 and the Tracking Streamer app produce it:

    - until `appears_at` (seconds after `start`): `identity_frame`;
    - then a tracked right hand drifting forward, a new pose at every ARKit update
      (`tracking_hz`) with sub-millimetre jitter, the left hand open (or pinching from
      `left_pinch_from`);
    - from `vanishes_at` (or `left_vanishes_at` for the left hand): that hand's last matrices,
      repeated unchanged, because the app keeps streaming what it last wrote for a hand ARKit no
      longer tracks.

    avp_stream replaces ``latest`` with a new dict at every gRPC update (100 Hz); a dict is built
    per read here, which is the same to a reader.
    """

    def __init__(self, clock: Callable[[], float], *, appears_at: float = 0.0,
                 vanishes_at: float | None = None, left_vanishes_at: float | None = None,
                 left_pinch_from: float | None = None, tracking_hz: float = 90.0,
                 seed: int = 0) -> None:
        self.clock = clock
        self.start = clock()
        self.appears_at, self.vanishes_at = appears_at, vanishes_at
        self.left_vanishes_at, self.left_pinch_from = left_vanishes_at, left_pinch_from
        self.tracking_hz = tracking_hz
        self.fingers = visionos_fingers(0.2, np.random.default_rng(seed))
        self.seed = seed

    def _update_index(self, t: float, until: float | None) -> int:
        if until is not None:
            t = min(t, until)
        return int(t * self.tracking_hz)

    def _anchor(self, update: int, x: float) -> np.ndarray:
        jitter = np.random.default_rng((self.seed, update)).normal(scale=2e-4, size=3)
        return rigid(np.zeros(3), np.array([x, 1.0, -0.3 - 0.05 * update / self.tracking_hz])
                     + jitter)

    @property
    def latest(self) -> dict[str, np.ndarray | float]:
        t = self.clock() - self.start
        if t < self.appears_at:
            return identity_frame()
        right = self._update_index(t, self.vanishes_at)
        left = self._update_index(t, self.left_vanishes_at)
        left_t = left / self.tracking_hz
        pinching = self.left_pinch_from is not None and left_t >= self.left_pinch_from
        frame = avp_frame(self._anchor(right, 0.0), self.fingers, pinch_m=0.08,
                          left_pinch_m=0.01 if pinching else 0.08)
        frame["left_wrist"] = (YUP2ZUP @ self._anchor(left, -0.3))[None]
        return frame
