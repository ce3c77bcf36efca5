"""Triangle meshes for every object, procedural ones generated deterministically and cached.

The same mesh serves three purposes: the convex collision shape of procedural objects, their
visual, and the surface that geometric point clouds are sampled from. Primitives get a mesh too
(for point clouds only; their physics uses exact primitive shapes).
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path
from typing import cast

import numpy as np
import trimesh

from sim.assets import cache_dir
from sim.errors import SimError
from sim.objects.spec import ObjectSpec

_MESH_VERSION = "3"  # bump when generation changes so cached files are regenerated


def _hex_prism(circumradius: float, half_height: float) -> trimesh.Trimesh:
    angles = np.arange(6) * np.pi / 3
    ring = np.stack([circumradius * np.cos(angles), circumradius * np.sin(angles)], axis=1)
    points = np.concatenate(
        [np.c_[ring, np.full(6, -half_height)], np.c_[ring, np.full(6, half_height)]]
    )
    return trimesh.convex.convex_hull(points)


def _convex_hull(semi_axes: np.ndarray, seed: int) -> trimesh.Trimesh:
    rng = np.random.default_rng(seed)
    # Points on the ellipsoid surface pushed inwards at random give a lumpy but convex rock.
    directions = rng.normal(size=(24, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    radii = rng.uniform(0.75, 1.0, size=(24, 1))
    return trimesh.convex.convex_hull(directions * radii * semi_axes)


def _signed_power(x: np.ndarray, p: float) -> np.ndarray:
    return np.sign(x) * np.abs(x) ** p


def _superellipsoid(semi_axes: np.ndarray, e1: float, e2: float) -> trimesh.Trimesh:
    # Parametric superquadric surface; exponents <= 1 keep it convex (PhysX needs convex hulls
    # for dynamic bodies, so we take the hull anyway to be safe against sampling artefacts).
    eta = np.linspace(-np.pi / 2, np.pi / 2, 17)
    omega = np.linspace(-np.pi, np.pi, 33)[:-1]
    eta, omega = np.meshgrid(eta, omega, indexing="ij")
    x = semi_axes[0] * _signed_power(np.cos(eta), e1) * _signed_power(np.cos(omega), e2)
    y = semi_axes[1] * _signed_power(np.cos(eta), e1) * _signed_power(np.sin(omega), e2)
    z = semi_axes[2] * _signed_power(np.sin(eta), e1)
    points = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    # The poles repeat one point 32 times; near-duplicates make qhull emit degenerate faces.
    return trimesh.convex.convex_hull(np.unique(points.round(6), axis=0))


def _on_most_stable_face(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Rotate `mesh` onto its most probable resting pose and centre its bounding box.

    Objects are placed on the table in their canonical (+z up) orientation; a random hull or a
    rounded superellipsoid standing on an unstable face would topple during the first second
    of every episode. (`compute_stable_poses` with sigma=0 is deterministic.)
    """
    transforms, probabilities = trimesh.poses.compute_stable_poses(mesh, sigma=0.0, n_samples=1)
    mesh = mesh.copy()
    mesh.apply_transform(transforms[int(np.argmax(probabilities))])
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh


def _primitive(spec: ObjectSpec) -> trimesh.Trimesh:
    d = spec.dims
    if spec.shape == "box":
        return trimesh.creation.box(extents=[2 * d[0], 2 * d[1], 2 * d[2]])
    if spec.shape == "cylinder":
        return trimesh.creation.cylinder(radius=d[0], height=2 * d[1], sections=32)
    if spec.shape == "sphere":
        return trimesh.creation.icosphere(subdivisions=3, radius=d[0])
    if spec.shape == "capsule":
        mesh = trimesh.creation.capsule(height=2 * d[1], radius=d[0], count=[16, 16])
        # trimesh builds it along z; Tandem's (and SAPIEN's) capsule lies along x.
        mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
        return mesh
    raise SimError(f"{spec.object_id}: {spec.shape!r} is not a primitive")


def generate_mesh(spec: ObjectSpec) -> trimesh.Trimesh:
    """Build the mesh of `spec` (no cache), centred on the shape's centre."""
    d = np.asarray(spec.dims, dtype=np.float64)
    if spec.shape == "hex_prism":
        mesh = _hex_prism(d[0], d[1])
    elif spec.shape == "convex_hull":
        mesh = _on_most_stable_face(_convex_hull(d[:3], spec.mesh_seed))
    elif spec.shape == "superellipsoid":
        mesh = _on_most_stable_face(_superellipsoid(d[:3], d[3], d[4]))
    else:
        mesh = _primitive(spec)
    if not mesh.is_watertight:
        raise SimError(f"{spec.object_id}: generated mesh is not watertight")
    return mesh


def _cache_key(spec: ObjectSpec) -> str:
    text = f"{_MESH_VERSION}|{spec.shape}|{spec.dims}|{spec.mesh_seed}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def mesh_file(spec: ObjectSpec) -> Path:
    """Path of the cached `.obj` of `spec`, generated (atomically) on first use."""
    path = cache_dir("meshes") / f"{spec.object_id}.{_cache_key(spec)}.obj"
    if not path.exists():
        tmp = path.with_suffix(f".{os.getpid()}.tmp.obj")
        generate_mesh(spec).export(tmp)
        os.replace(tmp, path)
    return path


@functools.lru_cache(maxsize=128)
def object_mesh(spec: ObjectSpec) -> trimesh.Trimesh:
    """The mesh of `spec`, in its local frame (cached in memory and on disk)."""
    if spec.is_procedural:
        # force="mesh" returns a Trimesh; trimesh annotates `load` with the general Geometry.
        mesh = cast(trimesh.Trimesh, trimesh.load(mesh_file(spec), force="mesh", process=False))
    else:
        mesh = generate_mesh(spec)
    return mesh


def rest_height(spec: ObjectSpec) -> float:
    """Height of the object's origin above the table when it rests in its canonical pose."""
    return float(-object_mesh(spec).bounds[0, 2])


def fits_the_hand(spec: ObjectSpec) -> bool:
    """Whether `spec` has the object set's graspable size (the catalog module docstring): the
    narrow side 2.5-5.2 cm (the Ability hand's thumb meets its fingers ~5 cm apart), a footprint
    at most 11 cm across, 2.5-12 cm tall."""
    extents = object_mesh(spec).extents
    return bool(0.025 <= min(extents[:2]) <= 0.052 and 2 * footprint_radius(spec) <= 0.11
                and 0.025 <= extents[2] <= 0.12)


def footprint_radius(spec: ObjectSpec) -> float:
    """Radius of the object's footprint on the table (for spacing objects apart)."""
    vertices = object_mesh(spec).vertices
    return float(np.max(np.linalg.norm(vertices[:, :2], axis=1)))
