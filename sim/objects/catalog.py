"""Tandem's object set: seeded families of primitives and procedural meshes, and its splits.

The set is a pure function of `CATALOG_SEED`, so every process, machine and later run sees the
same objects. The train / held-out split is decided per family by a hash of the object id, which
keeps it stable when families grow and guarantees every family appears in both splits (a
held-out set with no boxes in it would not test generalisation over boxes).

Sizes are chosen to be graspable by both robots: widths 3-5 cm, heights 4-10 cm, light
(density 400 kg/m^3). The Ability hand's thumb-to-finger span is what limits the width: its
fingers only reach about 5 cm below the palm and its opposed thumb meets them about 4-5 cm
apart, so wider objects get pushed or tipped instead of grasped.

Beside the set, each family also yields *synthesis objects* (`synthesis_object`, ids like
``convex_hull_g03``): more shapes from the same samplers, on a separate random stream, that only
grasp synthesis uses. Sessions never offer them and `catalog()` does not list them, so adding
them changes neither the set, nor its split, nor any session; they widen the shapes the grasp
policy learns from, which is what generalising to held-out objects needs (Neural Teleop trains
on a large object collection).
"""

from __future__ import annotations

import functools
import hashlib
import re
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from sim.errors import SimError
from sim.objects.spec import ObjectSpec, Split

CATALOG_SEED = 20240613
HELD_OUT_FRACTION = 0.25
MAX_SYNTHESIS_OBJECTS = 100
"""Synthesis objects per family at most (their ids have two digits)."""
_SYNTHESIS_DRAWS = 20
_SYNTHESIS_ID = re.compile(r"^(?P<family>[a-z_]+)_g(?P<index>\d{2})$")

Sampler = Callable[[np.random.Generator], tuple[float, ...]]

# family -> (count, sampler of dims). Ranges in metres; see ObjectSpec for what dims mean.
_FAMILIES: dict[str, tuple[int, Sampler]] = {
    "box": (4, lambda r: (r.uniform(0.015, 0.022), r.uniform(0.015, 0.022), r.uniform(0.02, 0.04))),
    "cylinder": (4, lambda r: (r.uniform(0.016, 0.022), r.uniform(0.03, 0.05))),
    "sphere": (3, lambda r: (r.uniform(0.02, 0.026),)),
    "capsule": (3, lambda r: (r.uniform(0.016, 0.02), r.uniform(0.015, 0.03))),
    "hex_prism": (4, lambda r: (r.uniform(0.018, 0.024), r.uniform(0.025, 0.04))),
    "convex_hull": (
        5,
        lambda r: (r.uniform(0.016, 0.024), r.uniform(0.016, 0.024), r.uniform(0.02, 0.035)),
    ),
    "superellipsoid": (
        5,
        lambda r: (
            r.uniform(0.016, 0.023), r.uniform(0.016, 0.023), r.uniform(0.02, 0.035),
            r.uniform(0.3, 1.0), r.uniform(0.3, 1.0),
        ),
    ),
}


def _hash01(text: str) -> float:
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "big") / 2.0**64


def _color(object_id: str) -> tuple[float, float, float, float]:
    h = _hash01("color:" + object_id)
    # A saturated hue per object so they are easy to tell apart in a viewer.
    r, g, b = (0.5 + 0.45 * np.cos(2 * np.pi * (h + k / 3)) for k in range(3))
    return (float(r), float(g), float(b), 1.0)


@functools.cache
def catalog() -> tuple[ObjectSpec, ...]:
    """Every object in the set, in a stable order."""
    objects: list[ObjectSpec] = []
    for family_index, (family, (count, _sample)) in enumerate(_FAMILIES.items()):
        rng = np.random.default_rng([CATALOG_SEED, family_index])
        ids = [f"{family}_{i:02d}" for i in range(count)]
        n_held_out = max(1, round(HELD_OUT_FRACTION * count))
        held_out = set(sorted(ids, key=lambda i: _hash01("split:" + i))[:n_held_out])
        for i, object_id in enumerate(ids):
            objects.append(_drawn(family, object_id, rng,
                                  split="held_out" if object_id in held_out else "train",
                                  mesh_seed=CATALOG_SEED + 1000 * family_index + i))
    return tuple(objects)


def _drawn(family: str, object_id: str, rng: np.random.Generator, *, split: Split,
           mesh_seed: int) -> ObjectSpec:
    """An object of `family` whose size `rng` draws with the family's sampler."""
    _, sample = _FAMILIES[family]
    return ObjectSpec(
        object_id=object_id,
        shape=family,  # type: ignore[arg-type]
        dims=tuple(round(float(v), 4) for v in sample(rng)),
        split=split,
        mesh_seed=mesh_seed,
        color=_color(object_id),
    )


def objects_in_split(split: Split) -> tuple[ObjectSpec, ...]:
    """Objects of one split ("train" or "held_out"), in catalog order."""
    if split not in ("train", "held_out"):
        raise SimError(f"unknown object split {split!r}; use 'train' or 'held_out'")
    return tuple(o for o in catalog() if o.split == split)


@functools.cache
def synthesis_object(family: str, index: int) -> ObjectSpec:
    """Synthesis object `index` of `family`: drawn like the family's catalog objects, from its
    own random stream (so it never repeats one of them), in the train split. A draw outside the
    set's graspable size (`fits_the_hand`: a random hull can come out flat) is drawn again, so
    the shapes the grasp policy learns from are the sizes sessions present."""
    from sim.objects.meshes import fits_the_hand

    if family not in _FAMILIES:
        raise SimError(f"unknown object family {family!r}; families: {', '.join(_FAMILIES)}")
    if not 0 <= index < MAX_SYNTHESIS_OBJECTS:
        raise SimError(f"synthesis object index must be in [0, {MAX_SYNTHESIS_OBJECTS}), "
                       f"got {index}")
    family_index = list(_FAMILIES).index(family)
    object_id = f"{family}_g{index:02d}"
    for attempt in range(_SYNTHESIS_DRAWS):
        rng = np.random.default_rng([CATALOG_SEED, family_index, 1, index, attempt])
        drawn = _drawn(family, object_id, rng, split="train", mesh_seed=0)
        spec = replace(drawn, mesh_seed=int(rng.integers(2**31)))  # drawn after the size
        if fits_the_hand(spec):
            return spec
    raise SimError(f"{object_id}: no graspable draw in {_SYNTHESIS_DRAWS} tries")


def synthesis_objects(per_family: int) -> tuple[ObjectSpec, ...]:
    """The first `per_family` synthesis objects of every family, family by family."""
    if not 0 <= per_family <= MAX_SYNTHESIS_OBJECTS:
        raise SimError(f"synthesis objects per family must be in [0, {MAX_SYNTHESIS_OBJECTS}], "
                       f"got {per_family}")
    return tuple(synthesis_object(family, i) for family in _FAMILIES for i in range(per_family))


def get_object(object_id: str) -> ObjectSpec:
    """The object with id `object_id`: one of the set, or a synthesis object."""
    for spec in catalog():
        if spec.object_id == object_id:
            return spec
    match = _SYNTHESIS_ID.match(object_id)
    if match and match["family"] in _FAMILIES:
        return synthesis_object(match["family"], int(match["index"]))
    raise SimError(f"unknown object {object_id!r}")


def sample_object(split: Split, rng: np.random.Generator) -> ObjectSpec:
    """One object of `split`, drawn uniformly with `rng`."""
    candidates = objects_in_split(split)
    return candidates[int(rng.integers(len(candidates)))]
