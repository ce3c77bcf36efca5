"""Tandem's object set (primitives + procedural meshes) with a train / held-out split.

`sim.objects.builder` (which imports ManiSkill) is not imported here, to keep this cheap.
"""

from sim.objects.catalog import (
    catalog,
    get_object,
    objects_in_split,
    sample_object,
    synthesis_objects,
)
from sim.objects.spec import SHAPES, ObjectSpec

__all__ = ["SHAPES", "ObjectSpec", "catalog", "get_object", "objects_in_split", "sample_object",
           "synthesis_objects"]
