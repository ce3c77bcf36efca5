"""insertion: put a can (cylinder) upright into a round container with little clearance."""

from __future__ import annotations

import numpy as np
import sapien
from mani_skill.utils.registration import register_env
from mani_skill.utils.structs.actor import Actor

from sim.objects.meshes import rest_height
from sim.tasks.base import TandemTaskEnv, yaw_quaternion
from sim.tasks.fixtures import build_round_container

ENV_ID = "TandemInsertion-v1"


@register_env(ENV_ID, max_episode_steps=2400)
class InsertionEnv(TandemTaskEnv):
    """A can and a cup whose inner radius exceeds the can's by `CLEARANCE`; success: the can
    stands in the cup (bottom near the cup floor, upright), at rest, released."""

    task_name = "insertion"
    target_families = ("cylinder",)

    CLEARANCE = 0.012  # m, radial
    DEPTH = 0.05  # m, container wall height above its floor
    MAX_TILT = 0.2  # rad
    BOTTOM_TOLERANCE = 0.012  # m above the container floor

    container: Actor

    def _load_fixtures(self) -> None:
        self.container = build_round_container(
            self.scene, "container", self.container_inner_radius, self.DEPTH
        )

    @property
    def container_inner_radius(self) -> float:
        """Inner radius of the container (depends on the loaded can)."""
        return self.target_spec.dims[0] + self.CLEARANCE

    def _fixture_actors(self) -> dict[str, Actor]:
        return {"container": self.container}

    def _place(self, rng: np.random.Generator) -> None:
        side = 1.0 if rng.random() < 0.5 else -1.0
        can_xy = [rng.uniform(-0.2, -0.1), -side * rng.uniform(0.04, 0.13)]
        cup_xy = [rng.uniform(-0.2, -0.1), side * rng.uniform(0.07, 0.14)]
        self.target.set_pose(
            sapien.Pose(
                p=[can_xy[0], can_xy[1], rest_height(self.target_spec)],
                q=yaw_quaternion(rng.uniform(-np.pi, np.pi)),
            )
        )
        self.container.set_pose(sapien.Pose(p=[cup_xy[0], cup_xy[1], 0.008]))

    def goal_pose_world(self) -> sapien.Pose:
        cup = self.actor_pose_world(self.container)
        return sapien.Pose(p=cup.p + [0.0, 0.0, rest_height(self.target_spec)], q=cup.q)

    def _goal_pose_reached(self) -> bool:
        can = self.actor_pose_world(self.target)
        goal = self.goal_pose_world()
        return bool(
            np.linalg.norm(can.p[:2] - goal.p[:2]) < self.CLEARANCE + 0.003
            and can.p[2] - goal.p[2] < self.BOTTOM_TOLERANCE
            and self.tilt(can) < self.MAX_TILT
        )
