"""pick_place: pick an object of the object set and put it into an open box."""

from __future__ import annotations

import numpy as np
import sapien
from mani_skill.utils.registration import register_env
from mani_skill.utils.structs.actor import Actor

from sim.objects.meshes import rest_height
from sim.tasks.base import TandemTaskEnv, yaw_quaternion
from sim.tasks.fixtures import build_open_box

ENV_ID = "TandemPickPlace-v1"


@register_env(ENV_ID, max_episode_steps=2400)
class PickPlaceEnv(TandemTaskEnv):
    """Object on one side of the table, open box on the other; success: object rests in the box
    (centre inside the walls, below the rim), released by the robot."""

    task_name = "pick_place"
    target_families = None  # any family of the chosen split

    BOX_INNER_HALF = (0.075, 0.075)
    BOX_WALL_HEIGHT = 0.05
    BOX_WALL = 0.01

    box: Actor

    def _load_fixtures(self) -> None:
        self.box = build_open_box(
            self.scene, "box", self.BOX_INNER_HALF, self.BOX_WALL_HEIGHT, self.BOX_WALL
        )

    def _fixture_actors(self) -> dict[str, Actor]:
        return {"box": self.box}

    def _place(self, rng: np.random.Generator) -> None:
        side = 1.0 if rng.random() < 0.5 else -1.0  # which side the box is on
        obj_xy = [rng.uniform(-0.2, -0.1), -side * rng.uniform(0.04, 0.14)]
        box_xy = [rng.uniform(-0.2, -0.12), side * rng.uniform(0.1, 0.16)]
        self.target.set_pose(
            sapien.Pose(
                p=[obj_xy[0], obj_xy[1], rest_height(self.target_spec)],
                q=yaw_quaternion(rng.uniform(-np.pi, np.pi)),
            )
        )
        self.box.set_pose(
            sapien.Pose(
                p=[box_xy[0], box_xy[1], self.BOX_WALL],
                q=yaw_quaternion(rng.uniform(-np.pi / 8, np.pi / 8)),
            )
        )

    def goal_pose_world(self) -> sapien.Pose:
        box = self.actor_pose_world(self.box)
        return sapien.Pose(p=box.p + [0.0, 0.0, rest_height(self.target_spec)], q=box.q)

    def _goal_pose_reached(self) -> bool:
        box = self.actor_pose_world(self.box)
        local = box.inv() * self.actor_pose_world(self.target)
        hx, hy = self.BOX_INNER_HALF
        return bool(abs(local.p[0]) < hx and abs(local.p[1]) < hy
                    and local.p[2] < self.BOX_WALL_HEIGHT)
