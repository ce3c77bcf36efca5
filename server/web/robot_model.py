"""The robot as the browser page draws it: kinematic tree + visual meshes, from the sim's URDF.

The page renders the robot from ``state.qpos`` with its own forward kinematics, so it needs the
URDF's joint tree (origins, axes, types), which joints the action drives and which the simulator
couples to them (`RobotSpec.coupled_joints`, the same rule the sim applies), and each link's
visual meshes. Meshes are converted once per process to a flat binary the page turns into a
three.js ``BufferGeometry`` without a loader:

    u32 vertex_count | u32 triangle_count | f32 positions[3 * vertex_count]
    | u32 indices[3 * triangle_count]                         (little endian, metres)

Everything is derived from the files mani-skill ships (`RobotSpec.urdf_path`), so the page can
never draw a robot other than the one the server simulates.
"""

from __future__ import annotations

import functools
import struct
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from sim.robots.specs import get_robot_spec

DEFAULT_COLOR = (0.7, 0.7, 0.72, 1.0)
MESH_HEADER = struct.Struct("<II")


class RobotModelError(Exception):
    """The robot's URDF or one of its meshes cannot be turned into a page model."""


@dataclass(frozen=True)
class MeshRef:
    mesh_id: str
    path: Path


def _floats(text: str | None, default: tuple[float, ...]) -> list[float]:
    if not text:
        return list(default)
    return [float(v) for v in text.split()]


def _origin(element: ET.Element | None) -> dict[str, list[float]]:
    origin = None if element is None else element.find("origin")
    return {"xyz": _floats(None if origin is None else origin.get("xyz"), (0.0, 0.0, 0.0)),
            "rpy": _floats(None if origin is None else origin.get("rpy"), (0.0, 0.0, 0.0))}


def _urdf_color(visual: ET.Element, materials: dict[str, list[float]]) -> list[float] | None:
    material = visual.find("material")
    if material is None:
        return None
    color = material.find("color")
    if color is not None and color.get("rgba"):
        return _floats(color.get("rgba"), DEFAULT_COLOR)
    return materials.get(material.get("name", ""))


@functools.cache
def robot_model(robot: str) -> tuple[dict[str, Any], dict[str, MeshRef]]:
    """(JSON model, mesh id -> file) of Tandem robot `robot` (raises `UnknownRobotError`)."""
    spec = get_robot_spec(robot)
    urdf = Path(spec.urdf_path)
    root = ET.parse(urdf).getroot()
    materials = {m.get("name", ""): _floats(m.find("color").get("rgba"), DEFAULT_COLOR)  # type: ignore[union-attr]
                 for m in root.findall("material") if m.find("color") is not None}
    meshes: dict[str, MeshRef] = {}
    links = []
    for link in root.findall("link"):
        visuals = []
        for visual in link.findall("visual"):
            geometry = visual.find("geometry")
            mesh = None if geometry is None else geometry.find("mesh")
            if mesh is None or not mesh.get("filename"):
                continue  # primitives: the robots Tandem uses draw every link from meshes
            path = (urdf.parent / mesh.get("filename", "")).resolve()
            mesh_id = f"m{len(meshes)}"
            meshes[mesh_id] = MeshRef(mesh_id, path)
            visuals.append({"mesh": mesh_id, **_origin(visual),
                            "scale": _floats(mesh.get("scale"), (1.0, 1.0, 1.0)),
                            "color": _urdf_color(visual, materials)})
        links.append({"name": link.get("name"), "visuals": visuals})
    joints = []
    for joint in root.findall("joint"):
        parent, child, axis = joint.find("parent"), joint.find("child"), joint.find("axis")
        joints.append({
            "name": joint.get("name"), "type": joint.get("type"),
            "parent": None if parent is None else parent.get("link"),
            "child": None if child is None else child.get("link"),
            **_origin(joint),
            "axis": _floats(None if axis is None else axis.get("xyz"), (1.0, 0.0, 0.0)),
        })
    model = {
        "robot": spec.name, "base_link": spec.base_link, "ee_link": spec.ee_link,
        "action_joints": list(spec.action_joint_names),
        "coupled": [{"name": c.name, "driver": c.driver, "multiplier": c.multiplier,
                     "offset": c.offset} for c in spec.coupled_joints],
        "rest_qpos": [float(v) for v in spec.rest_action],
        "links": links, "joints": joints,
        "frames": "every pose is in the robot base frame (URDF root link), +z up, metres",
    }
    return model, meshes


@functools.cache
def _mesh_blob(path: Path) -> tuple[bytes, tuple[float, float, float, float]]:
    import trimesh

    try:
        loaded = trimesh.load(str(path))
    except (OSError, ValueError, KeyError, IndexError) as exc:  # what trimesh raises on bad files
        raise RobotModelError(f"cannot load mesh {path.name}: {exc}") from None
    geometries = list(loaded.geometry.values()) if isinstance(loaded, trimesh.Scene) else [loaded]
    color = _mean_color(geometries)
    # A robot's visual mesh file loads as a Trimesh or a Scene of them (trimesh's `load` is
    # annotated with the general Geometry, which also covers paths and point clouds).
    if isinstance(loaded, trimesh.Scene):
        mesh = loaded.to_mesh()
    else:
        mesh = cast("trimesh.Trimesh", loaded)
    mesh.merge_vertices()
    vertices = np.ascontiguousarray(mesh.vertices, dtype="<f4")
    faces = np.ascontiguousarray(mesh.faces, dtype="<u4")
    blob = MESH_HEADER.pack(len(vertices), len(faces)) + vertices.tobytes() + faces.tobytes()
    return blob, color


def _mean_color(geometries: list[Any]) -> tuple[float, float, float, float]:
    """Area-weighted base colour of the meshes (textures are not shipped to the page)."""
    total, weight = np.zeros(4), 0.0
    for geometry in geometries:
        visual = getattr(geometry, "visual", None)
        material = getattr(visual, "material", None)
        main = getattr(material, "main_color", None)
        if main is None:
            continue
        area = float(getattr(geometry, "area", 1.0)) or 1.0
        total += area * np.asarray(main, dtype=np.float64) / 255.0
        weight += area
    if weight == 0.0:
        return DEFAULT_COLOR
    r, g, b, a = (float(v) for v in total / weight)
    return (r, g, b, a)


def mesh_blob(robot: str, mesh_id: str) -> bytes:
    """The binary mesh `mesh_id` of `robot` (KeyError if there is no such mesh)."""
    _, meshes = robot_model(robot)
    return _mesh_blob(meshes[mesh_id].path)[0]


def model_with_colors(robot: str) -> dict[str, Any]:
    """The JSON model with every visual's colour filled in (URDF colour, else the mesh's)."""
    model, meshes = robot_model(robot)
    links = []
    for link in model["links"]:
        visuals = []
        for visual in link["visuals"]:
            color = visual["color"] or list(_mesh_blob(meshes[visual["mesh"]].path)[1])
            visuals.append({**visual, "color": color})
        links.append({**link, "visuals": visuals})
    return {**model, "links": links}
