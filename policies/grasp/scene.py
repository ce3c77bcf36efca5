"""Grasp trials measure the grasp, not the task's other fixtures.

Grasp synthesis and the Table II evaluation run in a task scene (pick_place), whose fixtures
(the open box) stand next to the object. The grasp policy sees only the object's cloud and checks
collisions with the table, as in Neural Teleop; a trial that fails because the wrist met the box
would measure the layout, not the grasp. So after each reset these trials park every actor other
than the target far below the table (privileged access through `Workcell.env`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from sim.workcell import Observation, Workcell

PARKING_DEPTH = -2.0  # m below the table top


def park_fixtures(workcell: Workcell) -> list[str]:
    """Move every task actor except the target out of reach; returns their names."""
    import sapien

    env = workcell.env
    parked = []
    for index, (name, actor) in enumerate(env.task_actors().items()):
        if actor is env.target:
            continue
        actor.set_pose(sapien.Pose(p=[0.0, 3.0 * (index + 1), PARKING_DEPTH]))
        parked.append(name)
    return parked


def reset_for_grasping(workcell: Workcell, seed: int, object_id: str) -> Observation:
    """`Workcell.reset` with the fixtures parked; returns the observation after parking."""
    workcell.reset(seed=seed, options={"object_id": object_id})
    park_fixtures(workcell)
    return workcell.observe()

