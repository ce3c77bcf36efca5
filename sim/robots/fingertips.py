"""Which link is each finger's tip, and which hand joint closes that finger, per dexterous hand.

A force-adaptive hand policy needs both: the simulator reports contact per link, and the policy
turns each fingertip's force into a target for the joint that closes that finger. Cheap to
import (no simulator).

xarm7_ability: the tip is the distal segment ``<finger>_L2`` (the ``<finger>_tip`` links are
massless frames without collision shapes, so no contact ever lands on them). The four fingers
close with their ``_q1`` joint (``_q2`` follows it through the linkage); the thumb closes with
``thumb_q2`` (flexion), while ``thumb_q1`` rotates it into opposition and closes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

from sim.errors import SimError
from sim.robots.specs import get_robot_spec


@dataclass(frozen=True)
class Fingertips:
    """The fingers of one hand, in a fixed order (thumb first)."""

    robot: str
    fingers: tuple[str, ...]
    tip_links: tuple[str, ...]  # per finger, the link that carries its fingertip
    closing_joints: tuple[str, ...]  # per finger, the actuated joint that closes it

    def __post_init__(self) -> None:
        if not len(self.fingers) == len(self.tip_links) == len(self.closing_joints):
            raise SimError(f"{self.robot}: one tip link and one closing joint per finger")

    @property
    def closing_indices(self) -> tuple[int, ...]:
        """Per finger, the index of its closing joint in the hand part of the action."""
        names = get_robot_spec(self.robot).hand_joint_names
        return tuple(names.index(joint) for joint in self.closing_joints)


_ABILITY_FINGERS = ("thumb", "index", "middle", "ring", "pinky")
_HANDS = {
    "xarm7_ability": Fingertips(
        robot="xarm7_ability",
        fingers=_ABILITY_FINGERS,
        tip_links=tuple(f"{f}_L2" for f in _ABILITY_FINGERS),
        closing_joints=("thumb_q2", "index_q1", "middle_q1", "ring_q1", "pinky_q1"),
    ),
}
DEXTEROUS_ROBOTS: tuple[str, ...] = tuple(_HANDS)


def fingertips(robot: str) -> Fingertips:
    """The fingertips of `robot`'s hand; a `SimError` for a robot without a dexterous hand."""
    try:
        return _HANDS[robot]
    except KeyError:
        raise SimError(f"robot {robot!r} has no dexterous hand with fingertips; "
                       f"robots that have one: {', '.join(DEXTEROUS_ROBOTS)}") from None
