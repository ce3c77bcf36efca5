"""When the operator has brought the open hand to the object: the copilot's grasp trigger.

The rule: the hand's *grasp site*, a point in the palm frame where the object sits in the
Ability hand's grasps, comes within `near_m` of the target object's surface (or inside it).
The site is where both scripted grasps (`sim.scripted.grasps`) put the object: the side power
grasp presses it against the palm just past the thumb post (palm surface at 2.5 cm along the
palm normal, 9 cm along the fingers), the top grasp holds it under the fingers 10 cm out. At
(-1, 3, 11) cm it is inside the object at both grasps, and while the hand comes down to a top
grasp or in to a side grasp it crosses `near_m` = 2.5 cm only on the last stretch of the
approach: measured on the scripted approaches of pick_place seeds 2-9, the site is 2.9-3.6 cm
from a low object when the hand hovers 5 cm above it, under 1 cm once it is at the grasp.

The object's surface is sampled once per episode from its mesh (privileged simulator state,
like the scripted grasps use); every step costs one rigid transform of those points. The
meshes are convex, so a site behind every face plane is inside and at distance 0.

One grasp per approach: firing disarms the trigger, and it re-arms only once the site has
been farther than `rearm_m` from the object, so opening the hand next to the object (a
release) does not close it again at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.objects.meshes import object_mesh
from sim.objects.spec import ObjectSpec
from sim.pointcloud import sample_surface
from sim.scripted.motion import pose7_to_matrix

GRASP_SITE_IN_PALM = (-0.01, 0.03, 0.11)
"""m, in the Ability hand's palm frame (link ``base``: +z along the fingers, +y palm normal)."""
NEAR_M = 0.025
REARM_M = 0.06
SURFACE_POINTS = 512


@dataclass(frozen=True)
class ObjectSurface:
    """A convex object's surface points and face planes in its own frame."""

    points: np.ndarray  # (N, 3)
    normals: np.ndarray  # (F, 3) outward face normals
    offsets: np.ndarray  # (F,) n . x of each face's plane

    @classmethod
    def of(cls, spec: ObjectSpec, points: int = SURFACE_POINTS) -> ObjectSurface:
        mesh = object_mesh(spec)
        # A fixed generator: the same object has the same samples in every episode.
        surface, _ = sample_surface(mesh, points, np.random.default_rng(0))
        normals = np.asarray(mesh.face_normals, dtype=np.float64)
        offsets = np.einsum("ij,ij->i", normals, np.asarray(mesh.triangles[:, 0]))
        return cls(np.asarray(surface, dtype=np.float64), normals, offsets)

    def distance(self, point: np.ndarray) -> float:
        """m from `point` (object frame) to the surface; 0 inside."""
        if np.all(self.normals @ point <= self.offsets):
            return 0.0
        return float(np.min(np.linalg.norm(self.points - point, axis=1)))


def grasp_site(ee_pose: np.ndarray, site: tuple[float, float, float] = GRASP_SITE_IN_PALM
               ) -> np.ndarray:
    """The grasp site in the frame `ee_pose` (7: xyz + wxyz of the palm) is expressed in."""
    palm = pose7_to_matrix(np.asarray(ee_pose, dtype=np.float64))
    return np.asarray(palm[:3, :3] @ np.asarray(site) + palm[:3, 3])


@dataclass
class HandProximity:
    """The grasp trigger of one episode: `update` once per control step."""

    near_m: float = NEAR_M
    rearm_m: float = REARM_M
    surface: ObjectSurface | None = None
    armed: bool = True
    distance_m: float | None = field(default=None, init=False)
    """At the latest `update` (None before the first)."""

    def begin(self, surface: ObjectSurface) -> None:
        """A new episode's object; the trigger starts armed."""
        self.surface, self.armed, self.distance_m = surface, True, None

    def disarm(self) -> None:
        """A grasp started (by this trigger or a request): no second one on this approach."""
        self.armed = False

    def update(self, ee_pose: np.ndarray, object_pose: np.ndarray) -> bool:
        """Whether the open hand is at the object now (and the trigger armed). Poses (7,) in
        one frame (the robot base frame)."""
        if self.surface is None:
            return False
        obj = pose7_to_matrix(np.asarray(object_pose, dtype=np.float64))
        site = grasp_site(ee_pose)
        self.distance_m = self.surface.distance(obj[:3, :3].T @ (site - obj[:3, 3]))
        if not self.armed and self.distance_m > self.rearm_m:
            self.armed = True
        return self.armed and self.distance_m < self.near_m
