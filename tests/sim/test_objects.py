"""Object set: determinism, split, mesh validity, graspable sizes."""

from __future__ import annotations

import re

import numpy as np
import pytest

from sim.errors import SimError
from sim.objects import (
    SHAPES,
    catalog,
    get_object,
    objects_in_split,
    sample_object,
    synthesis_objects,
)
from sim.objects.catalog import MAX_SYNTHESIS_OBJECTS, synthesis_object
from sim.objects.meshes import (
    fits_the_hand,
    footprint_radius,
    generate_mesh,
    object_mesh,
    rest_height,
)


def test_split_is_disjoint_complete_and_covers_every_family() -> None:
    train = objects_in_split("train")
    held_out = objects_in_split("held_out")
    train_ids = {o.object_id for o in train}
    held_ids = {o.object_id for o in held_out}
    assert not train_ids & held_ids
    assert train_ids | held_ids == {o.object_id for o in catalog()}
    assert {o.shape for o in train} == set(SHAPES) == {o.shape for o in held_out}
    assert 0.15 < len(held_out) / len(catalog()) < 0.4


def test_catalog_is_deterministic_across_calls_and_regeneration() -> None:
    catalog.cache_clear()
    first = catalog()
    catalog.cache_clear()
    assert catalog() == first
    for spec in first:
        if spec.is_procedural:
            a, b = generate_mesh(spec), generate_mesh(spec)
            assert np.array_equal(a.vertices, b.vertices)
            # The cached file holds the same geometry as a fresh generation.
            assert np.allclose(np.sort(object_mesh(spec).vertices, axis=0),
                               np.sort(a.vertices, axis=0), atol=1e-6)


def test_procedural_objects_differ_from_each_other() -> None:
    hulls = [o for o in catalog() if o.shape == "convex_hull"]
    volumes = {round(object_mesh(o).volume, 9) for o in hulls}
    assert len(volumes) == len(hulls)


@pytest.mark.parametrize("spec", catalog() + synthesis_objects(2), ids=lambda s: s.object_id)
def test_meshes_are_watertight_convex_and_graspable(spec) -> None:
    mesh = object_mesh(spec)
    assert mesh.is_watertight and mesh.is_convex
    extents = mesh.extents
    # The Ability hand's thumb and fingers meet ~5 cm apart: the narrow side must fit.
    assert 0.025 <= min(extents[:2]) <= 0.052, extents
    assert 2 * footprint_radius(spec) <= 0.11 and 0.025 <= extents[2] <= 0.12, extents
    assert rest_height(spec) == pytest.approx(extents[2] / 2, abs=2e-3)


def test_sampling_is_deterministic_per_rng_and_stays_in_the_split() -> None:
    draws = [sample_object("held_out", np.random.default_rng(7)).object_id for _ in range(3)]
    assert len(set(draws)) == 1
    many = {sample_object("train", np.random.default_rng(s)).object_id for s in range(60)}
    assert many <= {o.object_id for o in objects_in_split("train")} and len(many) > 5


def test_synthesis_objects_are_new_shapes_of_every_family_outside_the_set() -> None:
    extra = synthesis_objects(3)
    assert len(extra) == 3 * len(SHAPES) and {o.shape for o in extra} == set(SHAPES)
    assert synthesis_objects(3) == extra  # a pure function of the index, as the set is
    assert synthesis_objects(2) == tuple(o for o in extra if not o.object_id.endswith("02"))
    ids = {o.object_id for o in extra}
    assert len(ids) == len(extra) and not ids & {o.object_id for o in catalog()}
    assert {o.split for o in extra} == {"train"}
    # Their own random stream: no synthesis object repeats an object of the set.
    assert not {(o.shape, o.dims) for o in extra} & {(o.shape, o.dims) for o in catalog()}
    assert all(fits_the_hand(o) for o in extra)  # flat draws were drawn again
    assert len({o.mesh_seed for o in extra + catalog()}) == len(extra) + len(catalog())
    for spec in extra:
        assert get_object(spec.object_id) == spec
    assert synthesis_objects(0) == ()


def test_sessions_are_never_offered_a_synthesis_object() -> None:
    drawn = {sample_object(split, np.random.default_rng(s)).object_id
             for split in ("train", "held_out") for s in range(100)}
    assert drawn <= {o.object_id for o in catalog()}
    assert not any(re.fullmatch(r".*_g\d\d", object_id) for object_id in drawn)


def test_bad_synthesis_objects_are_sim_errors() -> None:
    with pytest.raises(SimError, match="family"):
        synthesis_object("teapot", 0)
    with pytest.raises(SimError, match="index"):
        synthesis_object("box", MAX_SYNTHESIS_OBJECTS)
    with pytest.raises(SimError):
        synthesis_objects(-1)
    with pytest.raises(SimError):
        get_object("teapot_g01")


def test_bad_names_are_sim_errors() -> None:
    with pytest.raises(SimError):
        objects_in_split("test")  # type: ignore[arg-type]
    with pytest.raises(SimError):
        get_object("teapot")


def test_procedural_objects_rest_on_a_stable_face(workcell) -> None:
    """Placed upright on the table, no object of the set topples by itself."""
    import numpy as np

    cell = workcell("pick_place", "panda")
    for spec in [o for o in catalog() if o.shape in ("convex_hull", "superellipsoid", "hex_prism")]:
        start = cell.reset(0, {"object_id": spec.object_id}).objects[spec.object_id]
        for _ in range(20):
            obs = cell.step(cell.spec.rest_action)
        end = obs.objects[spec.object_id]
        assert np.linalg.norm(end[:3] - start[:3]) < 0.003, spec.object_id


def test_a_synthesis_object_is_placed_like_an_object_of_the_set(workcell) -> None:
    """Grasp synthesis resets the workcell with a synthesis object's id: it is built from its
    own mesh and rests on the table."""
    cell = workcell("pick_place", "panda")
    spec = synthesis_object("convex_hull", 1)
    obs = cell.reset(0, {"object_id": spec.object_id})
    assert obs.target_object == spec.object_id
    start = obs.objects[spec.object_id]
    assert start[2] == pytest.approx(rest_height(spec), abs=3e-3)
    for _ in range(20):
        obs = cell.step(cell.spec.rest_action)
    assert np.linalg.norm(obs.objects[spec.object_id][:3] - start[:3]) < 0.003
