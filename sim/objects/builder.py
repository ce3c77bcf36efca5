"""Turn an `ObjectSpec` into a ManiSkill actor (imports sapien/mani_skill: keep it lazy)."""

from __future__ import annotations

import numpy as np
import sapien
from mani_skill.envs.scene import ManiSkillScene
from mani_skill.utils.structs.actor import Actor

import sim.assets  # noqa: F401  (MS_ASSET_DIR before mani_skill)
from sim.objects.meshes import mesh_file
from sim.objects.spec import ObjectSpec

# Rubber-like grip: the Ability hand's fingers are force-limited, slippery objects drop.
OBJECT_STATIC_FRICTION = 1.0
OBJECT_DYNAMIC_FRICTION = 0.9
# PhysX resolves interpenetration at up to 1e30 m/s by default: a finger that closes onto a
# light object then fires it across the room. 1 m/s is ample for resting and grasp contacts.
MAX_DEPENETRATION_VELOCITY = 1.0

# SAPIEN's cylinder and capsule lie along local x; a can stands along z in Tandem's convention.
_X_TO_Z = sapien.Pose(q=[np.cos(-np.pi / 4), 0.0, np.sin(-np.pi / 4), 0.0])


def object_material() -> sapien.physx.PhysxMaterial:
    """Physics material shared by every object of the set."""
    return sapien.physx.PhysxMaterial(
        static_friction=OBJECT_STATIC_FRICTION,
        dynamic_friction=OBJECT_DYNAMIC_FRICTION,
        restitution=0.0,
    )


def build_object(
    scene: ManiSkillScene,
    spec: ObjectSpec,
    name: str,
    initial_pose: sapien.Pose | None = None,
    *,
    kinematic: bool = False,
) -> Actor:
    """Add `spec` to `scene` as a dynamic (or kinematic) actor called `name`."""
    builder = scene.create_actor_builder()
    material = object_material()
    visual = sapien.render.RenderMaterial(base_color=list(spec.color))
    d = spec.dims
    density = spec.density
    if spec.shape == "box":
        builder.add_box_collision(half_size=d[:3], material=material, density=density)
        builder.add_box_visual(half_size=d[:3], material=visual)
    elif spec.shape == "cylinder":
        builder.add_cylinder_collision(
            _X_TO_Z, radius=d[0], half_length=d[1], material=material, density=density
        )
        builder.add_cylinder_visual(_X_TO_Z, radius=d[0], half_length=d[1], material=visual)
    elif spec.shape == "sphere":
        builder.add_sphere_collision(radius=d[0], material=material, density=density)
        builder.add_sphere_visual(radius=d[0], material=visual)
    elif spec.shape == "capsule":
        builder.add_capsule_collision(
            radius=d[0], half_length=d[1], material=material, density=density
        )
        builder.add_capsule_visual(radius=d[0], half_length=d[1], material=visual)
    else:
        path = str(mesh_file(spec))
        builder.add_convex_collision_from_file(path, material=material, density=density)
        builder.add_visual_from_file(path, material=visual)
    builder.initial_pose = initial_pose if initial_pose is not None else sapien.Pose()
    if kinematic:
        return builder.build_kinematic(name)
    actor = builder.build(name)
    for body in actor._bodies:
        body.set_max_depenetration_velocity(MAX_DEPENETRATION_VELOCITY)
    return actor
