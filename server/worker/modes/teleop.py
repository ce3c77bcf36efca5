"""``teleop``: the human drives arm and hand; input loss holds the robot.

Everything it does is the human's side that every mode shares (`ControlMode`): the operator's
device through the clutch and the IK for the arm, their trigger or tracked hand for the hand,
a hold (clutch open, last targets) whenever the arbiter says nobody drives.
"""

from __future__ import annotations

from server.worker.modes.base import ControlMode


class TeleopMode(ControlMode):
    name = "teleop"
