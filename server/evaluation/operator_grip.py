"""The simulated operators' own grasp pose as a hand-trial approach (``tandem eval hand-tactile
--approach operator``).

Where a copilot session's hand policy really has to close: at the pose Tandem's simulated
operator aims its reach at (`clients.sim_operator.grasp.GraspStrategy`, the top cage grip
sized by eye), here from the object's true pose, so the aim is perfect and only the grip is
tested; the hand waits open as a copilot session's does (`ability_cage_preshape`). It is what
the copilot's open posture, its force-controller constants (`CAGE_GRIP`) and the learned hand
policy's training approaches were chosen on (train objects and seeds only).
"""

from __future__ import annotations

import numpy as np

from sim.objects.spec import ObjectSpec
from sim.scripted.grasps import Grasp, ability_cage_grasp
from sim.scripted.hand_trial import GraspSource
from sim.scripted.motion import make_pose

OPERATOR = "operator"


def operator_grip(robot: str) -> GraspSource:
    """The grasp source of `robot`'s simulated operator (a `SimOperatorError` for a robot it
    has no grasp for)."""
    from clients.sim_operator.grasp import get_strategy

    strategy = get_strategy(robot)

    def source(spec: ObjectSpec, pose: np.ndarray, rng: np.random.Generator) -> Grasp:
        position, rotation = strategy.grasp_pose(pose[:3, 3], pose[:3, :3])
        pregrasp = strategy.pregrasp(position, rotation)
        postures = ability_cage_grasp(spec, pose)  # the copilot's open hand, the cage's closed
        return Grasp(make_pose(rotation, position), make_pose(rotation, pregrasp),
                     postures.preshape, postures.closed, postures.open,
                     approach_height=strategy.approach_height)

    return source
