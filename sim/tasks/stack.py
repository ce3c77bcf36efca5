"""stack: put a hexagonal prism on top of a cube."""

from __future__ import annotations

import numpy as np
import sapien
from mani_skill.utils.registration import register_env
from mani_skill.utils.structs.actor import Actor

from sim.objects.builder import build_object
from sim.objects.meshes import rest_height
from sim.objects.spec import ObjectSpec
from sim.tasks.base import TandemTaskEnv, yaw_quaternion

ENV_ID = "TandemStack-v1"

BASE_CUBE = ObjectSpec(
    object_id="cube", shape="box", dims=(0.03, 0.03, 0.03), split="train",
    color=(0.2, 0.45, 0.8, 1.0), density=1000.0,
)


@register_env(ENV_ID, max_episode_steps=2400)
class StackEnv(TandemTaskEnv):
    """A hex prism (from the split's hex prisms) and a 6 cm cube; success: the prism stands on
    the cube's top face, upright, at rest and released."""

    task_name = "stack"
    target_families = ("hex_prism",)

    EDGE_MARGIN = 0.005  # m: the prism's centre must be this far inside the cube's top face
    Z_TOLERANCE = 0.012  # m between the prism's bottom and the cube's top
    MAX_TILT = 0.25  # rad

    cube: Actor

    def _load_fixtures(self) -> None:
        self.cube = build_object(self.scene, BASE_CUBE, "cube")

    def _fixture_actors(self) -> dict[str, Actor]:
        return {"cube": self.cube}

    def _place(self, rng: np.random.Generator) -> None:
        side = 1.0 if rng.random() < 0.5 else -1.0
        prism_xy = [rng.uniform(-0.2, -0.1), -side * rng.uniform(0.04, 0.13)]
        cube_xy = [rng.uniform(-0.2, -0.1), side * rng.uniform(0.06, 0.13)]
        self.target.set_pose(
            sapien.Pose(
                p=[prism_xy[0], prism_xy[1], rest_height(self.target_spec)],
                q=yaw_quaternion(rng.uniform(-np.pi, np.pi)),
            )
        )
        self.cube.set_pose(
            sapien.Pose(
                p=[cube_xy[0], cube_xy[1], BASE_CUBE.dims[2]],
                q=yaw_quaternion(rng.uniform(-np.pi / 4, np.pi / 4)),
            )
        )

    def goal_pose_world(self) -> sapien.Pose:
        cube = self.actor_pose_world(self.cube)
        top = cube.p[2] + BASE_CUBE.dims[2]
        return sapien.Pose(p=[cube.p[0], cube.p[1], top + rest_height(self.target_spec)], q=cube.q)

    def _goal_pose_reached(self) -> bool:
        prism = self.actor_pose_world(self.target)
        goal = self.goal_pose_world()
        # Stacked = the prism's centre of mass is over the cube's top face (so the cube carries
        # it), its bottom sits on that face, and it stands upright.
        local = self.actor_pose_world(self.cube).inv() * prism
        over_top = max(abs(local.p[0]), abs(local.p[1])) < BASE_CUBE.dims[0] - self.EDGE_MARGIN
        return bool(
            over_top
            and abs(prism.p[2] - goal.p[2]) < self.Z_TOLERANCE
            and self.tilt(prism) < self.MAX_TILT
        )

    def _settled(self) -> bool:
        return super()._settled() and self.is_static(self.cube)
