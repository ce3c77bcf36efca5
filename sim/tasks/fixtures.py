"""Static task furniture built from primitive boxes: an open box and a round container."""

from __future__ import annotations

import numpy as np
import sapien
from mani_skill.envs.scene import ManiSkillScene
from mani_skill.utils.structs.actor import Actor

import sim.assets  # noqa: F401

FIXTURE_COLOR = (0.55, 0.45, 0.35, 1.0)


def _material() -> sapien.physx.PhysxMaterial:
    return sapien.physx.PhysxMaterial(static_friction=0.6, dynamic_friction=0.5, restitution=0.0)


def build_open_box(
    scene: ManiSkillScene,
    name: str,
    inner_half_size: tuple[float, float],
    wall_height: float,
    wall_thickness: float = 0.01,
) -> Actor:
    """A kinematic open-top box; its origin is the centre of the floor's top face (z = 0)."""
    hx, hy = inner_half_size
    t, h = wall_thickness, wall_height
    builder = scene.create_actor_builder()
    visual = sapien.render.RenderMaterial(base_color=list(FIXTURE_COLOR))
    parts = [  # (centre, half size)
        ((0.0, 0.0, -t / 2), (hx + t, hy + t, t / 2)),  # floor
        ((hx + t / 2, 0.0, h / 2), (t / 2, hy + t, h / 2)),
        ((-hx - t / 2, 0.0, h / 2), (t / 2, hy + t, h / 2)),
        ((0.0, hy + t / 2, h / 2), (hx, t / 2, h / 2)),
        ((0.0, -hy - t / 2, h / 2), (hx, t / 2, h / 2)),
    ]
    for centre, half in parts:
        pose = sapien.Pose(p=list(centre))
        builder.add_box_collision(pose, half_size=half, material=_material())
        builder.add_box_visual(pose, half_size=half, material=visual)
    builder.initial_pose = sapien.Pose(p=[0, 0, t])
    return builder.build_kinematic(name)


def build_round_container(
    scene: ManiSkillScene,
    name: str,
    inner_radius: float,
    depth: float,
    wall_thickness: float = 0.008,
    segments: int = 16,
) -> Actor:
    """A kinematic cup: a floor plus a ring of wall slabs; origin = centre of the floor top."""
    builder = scene.create_actor_builder()
    visual = sapien.render.RenderMaterial(base_color=list(FIXTURE_COLOR))
    t = wall_thickness
    outer = inner_radius + t
    floor = sapien.Pose(p=[0, 0, -t / 2])
    builder.add_cylinder_collision(
        sapien.Pose(p=[0, 0, -t / 2], q=[np.cos(-np.pi / 4), 0, np.sin(-np.pi / 4), 0]),
        radius=outer, half_length=t / 2, material=_material(),
    )
    builder.add_cylinder_visual(
        sapien.Pose(p=floor.p, q=[np.cos(-np.pi / 4), 0, np.sin(-np.pi / 4), 0]),
        radius=outer, half_length=t / 2, material=visual,
    )
    # Slabs a little wider than the chord so neighbours overlap and leave no gaps.
    half_width = (inner_radius + t) * np.tan(np.pi / segments) * 1.05
    for k in range(segments):
        angle = 2 * np.pi * k / segments
        centre = (inner_radius + t / 2) * np.array([np.cos(angle), np.sin(angle)])
        pose = sapien.Pose(
            p=[centre[0], centre[1], depth / 2], q=[np.cos(angle / 2), 0, 0, np.sin(angle / 2)]
        )
        half = (t / 2, half_width, depth / 2)
        builder.add_box_collision(pose, half_size=half, material=_material())
        builder.add_box_visual(pose, half_size=half, material=visual)
    builder.initial_pose = sapien.Pose(p=[0, 0, t])
    return builder.build_kinematic(name)
