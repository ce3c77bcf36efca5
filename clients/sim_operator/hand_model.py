"""A synthetic human hand: 21 keypoints (protocol order) from open (0) to closed (1).

Two ways of closing, as people grasp: a ``power`` grasp (a fist around a handle, what the
Ability hand mirrors) and a ``pinch`` (thumb tip to index tip, what a person does to work a
parallel gripper: the server reads the thumb-index distance).

Built like a hand, not like a lookup table: each finger is a chain of three bones of an average
adult right hand, rooted at its knuckle on a slightly arched palm; closing flexes the MCP, PIP
and DIP joints together (about 80, 100 and 60 degrees at a fist, the coupled synergy of a power
grasp) and brings the splayed fingers together. The thumb swings from the palm's side into
opposition across it while its MCP and IP joints flex. Bone lengths therefore never change with
closure — the invariant a tracker's hand obeys too — and the retargeter sees a plausible hand.

Wrist frame (metres), the hand frame of ``docs/protocol.md`` / ``sim.teleop.hand_keypoints``:
origin at the wrist; +x the palm normal, out of the palm (the side the fingers close towards);
+z from the wrist towards the middle knuckle (along the fingers); +y = z x x, towards the thumb
of a right hand. A left hand is the mirror image (y flipped, so +y points to its little finger).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from clients.sim_operator.errors import SimOperatorError
from protocol.hand import HAND_KEYPOINT_NAMES, NUM_HAND_KEYPOINTS
from protocol.rotations import axis_angle_to_matrix

PALMAR = np.array([1.0, 0.0, 0.0])  # out of the palm
RADIAL = np.array([0.0, 1.0, 0.0])  # towards the thumb (right hand)
DISTAL = np.array([0.0, 0.0, 1.0])  # along the fingers


@dataclass(frozen=True)
class FingerGeometry:
    knuckle: tuple[float, float, float]  # (radial, palmar, distal) of the MCP joint
    bones: tuple[float, float, float]  # proximal, middle, distal phalanx lengths
    splay_deg: float  # spread towards the thumb at an open hand


# Average adult proportions (hand length ~0.19 m), after anthropometric tables.
FINGERS: dict[str, FingerGeometry] = {
    "index": FingerGeometry((0.024, 0.004, 0.090), (0.040, 0.024, 0.020), 8.0),
    "middle": FingerGeometry((0.002, 0.005, 0.094), (0.045, 0.028, 0.021), 0.0),
    "ring": FingerGeometry((-0.018, 0.004, 0.088), (0.042, 0.027, 0.020), -7.0),
    "pinky": FingerGeometry((-0.036, 0.002, 0.078), (0.033, 0.019, 0.018), -15.0),
}
THUMB_CMC = (0.022, 0.012, 0.028)
THUMB_BONES = (0.046, 0.032, 0.028)  # metacarpal, proximal, distal

# Joint flexion at a full fist (degrees): MCP, PIP, DIP; thumb MCP, IP.
FIST_FLEXION_DEG = (80.0, 100.0, 60.0)
THUMB_FIST_FLEXION_DEG = (35.0, 55.0)
# A closed pinch: the index bends moderately to meet the thumb, the other fingers curl away.
PINCH_INDEX_FLEXION_DEG = (40.0, 45.0, 20.0)
PINCH_OTHER_FINGERS_CLOSURE = 0.6
GRASP_STYLES = ("power", "pinch")


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _frame(radial: float, palmar: float, distal: float) -> np.ndarray:
    return radial * RADIAL + palmar * PALMAR + distal * DISTAL


class SyntheticHand:
    """Keypoints of a right (or mirrored left) hand for a closure in [0, 1]."""

    def __init__(self, handedness: str = "right", size: float = 1.0) -> None:
        if handedness not in ("right", "left"):
            raise SimOperatorError(f"handedness must be 'right' or 'left', not {handedness!r}")
        if not 0.5 <= size <= 1.5:
            raise SimOperatorError(f"hand size factor {size} is not a human hand")
        self.handedness = handedness
        self.size = size

    def keypoints(self, closure: float, style: str = "power",
                  thumb: float | None = None) -> np.ndarray:
        """(21, 3) keypoints in the wrist frame, in ``protocol.hand.HAND_KEYPOINT_NAMES`` order.

        ``thumb`` (power style only) moves the thumb on its own, e.g. into opposition while the
        fingers stay open — the pre-shape people take before closing around an object.
        """
        if not np.isfinite(closure) or (thumb is not None and not np.isfinite(thumb)):
            raise SimOperatorError(f"closure must be finite, got {closure}, thumb {thumb}")
        if style not in GRASP_STYLES:
            raise SimOperatorError(f"grasp style must be one of {GRASP_STYLES}, not {style!r}")
        c = float(np.clip(closure, 0.0, 1.0))
        points = np.zeros((NUM_HAND_KEYPOINTS, 3))
        for index, name in enumerate(("index", "middle", "ring", "pinky")):
            start = 5 + 4 * index
            if style == "power":
                points[start:start + 4] = self._finger(FINGERS[name], c)
            elif name == "index":
                points[start:start + 4] = self._finger(FINGERS[name], c, PINCH_INDEX_FLEXION_DEG)
            else:
                points[start:start + 4] = self._finger(FINGERS[name],
                                                       c * PINCH_OTHER_FINGERS_CLOSURE)
        if style == "power":
            points[1:5] = self._thumb(c if thumb is None else float(np.clip(thumb, 0.0, 1.0)))
        else:
            points[1:5] = self._pinching_thumb(c, points[8])
        points *= self.size
        if self.handedness == "left":
            points[:, 1] *= -1.0
        return points

    def _finger(self, finger: FingerGeometry, c: float,
                flexion_deg: tuple[float, float, float] = FIST_FLEXION_DEG) -> np.ndarray:
        knuckle = _frame(*finger.knuckle)
        # Fingers close together as they flex (splay fades out), rotating about the palm normal.
        splay = np.deg2rad(finger.splay_deg * (1.0 - c))
        direction = axis_angle_to_matrix(PALMAR, -splay) @ DISTAL
        # Flexion turns each bone about the axis across the finger, towards the palm side.
        flex_axis = _unit(np.cross(direction, PALMAR))
        joints = [knuckle]
        angle = 0.0
        for bone, fist_deg in zip(finger.bones, flexion_deg, strict=True):
            angle += np.deg2rad(fist_deg) * c
            bone_direction = axis_angle_to_matrix(flex_axis, angle) @ direction
            joints.append(joints[-1] + bone * bone_direction)
        return np.array(joints)

    def _thumb(self, c: float) -> np.ndarray:
        cmc = _frame(*THUMB_CMC)
        # Open: the thumb lies beside the palm, pointing radially and distally. Closed: it has
        # swung into opposition, across and in front of the palm.
        open_direction = _unit(_frame(0.70, 0.15, 0.70))
        opposed_direction = _unit(_frame(0.15, 0.75, 0.65))
        metacarpal = _unit((1.0 - c) * open_direction + c * opposed_direction)
        # The thumb's own flexion folds it towards the little finger (ulnar) and the palm.
        fold = _unit(_frame(-0.8, 0.6, 0.0))
        flex_axis = _unit(np.cross(metacarpal, fold))
        joints = [cmc, cmc + THUMB_BONES[0] * metacarpal]
        angle = 0.0
        for bone, fist_deg in zip(THUMB_BONES[1:], THUMB_FIST_FLEXION_DEG, strict=True):
            angle += np.deg2rad(fist_deg) * c
            direction = axis_angle_to_matrix(flex_axis, angle) @ metacarpal
            joints.append(joints[-1] + bone * direction)
        return np.array(joints)


    def _pinching_thumb(self, c: float, index_tip: np.ndarray) -> np.ndarray:
        """The thumb reaching for the index tip: its tip goes from the open pose to the index
        tip; the two distal bones are solved as a two-bone chain so lengths stay exact."""
        open_thumb = self._thumb(0.0)
        cmc = open_thumb[0]
        pinch_direction = _unit(_frame(0.45, 0.50, 0.75))
        metacarpal = _unit((1.0 - c) * _unit(open_thumb[1] - cmc) + c * pinch_direction)
        mcp = cmc + THUMB_BONES[0] * metacarpal
        target = (1.0 - c) * open_thumb[3] + c * index_tip
        # The thumb's knuckle bulges away from the palm (radially and dorsally).
        outward = _unit(_frame(0.7, -0.7, 0.0))
        ip, tip = _two_bone_chain(mcp, target, THUMB_BONES[1], THUMB_BONES[2], outward)
        return np.array([cmc, mcp, ip, tip])


def _two_bone_chain(base: np.ndarray, target: np.ndarray, first: float, second: float,
                    bend: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint and tip of a two-bone chain from ``base`` towards ``target`` (reached if it can
    be), the joint bulging towards ``bend``."""
    offset = target - base
    distance = float(np.linalg.norm(offset))
    direction = offset / distance if distance > 1e-9 else _unit(bend)
    reach = float(np.clip(distance, abs(first - second) + 1e-6, first + second - 1e-6))
    along = (first * first - second * second + reach * reach) / (2.0 * reach)
    height = float(np.sqrt(max(0.0, first * first - along * along)))
    side = bend - np.dot(bend, direction) * direction
    side = _unit(side) if np.linalg.norm(side) > 1e-9 else _unit(np.cross(direction, DISTAL))
    joint = base + along * direction + height * side
    tip = joint + second * _unit(base + reach * direction - joint)
    return joint, tip


def bone_pairs() -> list[tuple[int, int]]:
    """(parent, child) keypoint indices of every bone, protocol order."""
    pairs = [(0, 1), (1, 2), (2, 3), (3, 4)]
    for start in (5, 9, 13, 17):
        pairs += [(0, start), (start, start + 1), (start + 1, start + 2), (start + 2, start + 3)]
    return pairs


assert len(HAND_KEYPOINT_NAMES) == NUM_HAND_KEYPOINTS == 21
