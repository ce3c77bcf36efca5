"""What an object of Tandem's object set is: a shape, its size, and how it was generated.

Every object's local frame has its origin at the shape's centre and +z up in the orientation it
rests in on the table, so `rest_height` alone places it on the table.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Shape = Literal[
    "box", "cylinder", "sphere", "capsule", "hex_prism", "convex_hull", "superellipsoid"
]
Split = Literal["train", "held_out"]

SHAPES: tuple[str, ...] = (
    "box", "cylinder", "sphere", "capsule", "hex_prism", "convex_hull", "superellipsoid",
)


@dataclass(frozen=True)
class ObjectSpec:
    """One object. `dims` depends on `shape` (all in metres):

    - box: (half_x, half_y, half_z)
    - cylinder: (radius, half_height) — axis along local z (a can standing up)
    - sphere: (radius,)
    - capsule: (radius, half_length) — axis along local x (lies on the table)
    - hex_prism: (circumradius, half_height) — axis along local z
    - convex_hull: (semi_x, semi_y, semi_z) of the ellipsoid its random points are drawn in
    - superellipsoid: (semi_x, semi_y, semi_z, exponent_e1, exponent_e2)

    `mesh_seed` makes procedural shapes deterministic; primitives ignore it.
    """

    object_id: str
    shape: Shape
    dims: tuple[float, ...]
    split: Split
    mesh_seed: int = 0
    color: tuple[float, float, float, float] = (0.8, 0.3, 0.2, 1.0)
    density: float = 1000.0  # kg/m^3 (water, wood, filled plastic): 20-130 g objects

    @property
    def is_procedural(self) -> bool:
        """Whether the shape is a generated mesh (vs. a physics primitive)."""
        return self.shape in ("hex_prism", "convex_hull", "superellipsoid")
