"""The page's robot model: its kinematic tree reproduces Pinocchio's forward kinematics, and its
meshes decode to what the URDF's files hold."""

from __future__ import annotations

import struct

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from server.web.robot_model import MESH_HEADER, mesh_blob, model_with_colors, robot_model
from sim.robots.specs import ROBOT_NAMES, get_robot_spec
from sim.teleop.ik import ArmIK


def _origin(xyz: list[float], rpy: list[float]) -> np.ndarray:
    transform = np.eye(4)
    # URDF rpy = fixed-axis x, y, z rotations (extrinsic xyz).
    transform[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    transform[:3, 3] = xyz
    return transform


def _link_pose(model: dict, link: str, values: dict[str, float]) -> np.ndarray:
    """T_root_link by walking the JSON tree the way the page does (an independent re-write)."""
    by_child = {j["child"]: j for j in model["joints"]}
    chain = []
    while link in by_child:
        chain.append(by_child[link])
        link = by_child[link]["parent"]
    pose = np.eye(4)
    for joint in reversed(chain):
        motion = np.eye(4)
        q = values.get(joint["name"], 0.0)
        axis = np.asarray(joint["axis"]) / np.linalg.norm(joint["axis"])
        if joint["type"] in ("revolute", "continuous"):
            motion[:3, :3] = Rotation.from_rotvec(axis * q).as_matrix()
        elif joint["type"] == "prismatic":
            motion[:3, 3] = axis * q
        pose = pose @ _origin(joint["xyz"], joint["rpy"]) @ motion
    assert link == model["base_link"], "every chain ends at the base link"
    return pose


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_tree_forward_kinematics_matches_pinocchio(robot: str) -> None:
    model, _ = robot_model(robot)
    spec = get_robot_spec(robot)
    ik = ArmIK.for_robot(robot)
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = rng.uniform(spec.arm_lower, spec.arm_upper)
        values = dict(zip(spec.arm_joint_names, q, strict=True))
        np.testing.assert_allclose(_link_pose(model, spec.ee_link, values), ik.forward(q),
                                   atol=1e-6)


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_model_names_the_action_and_coupled_joints(robot: str) -> None:
    model = model_with_colors(robot)
    spec = get_robot_spec(robot)
    joint_names = {j["name"] for j in model["joints"]}
    assert model["action_joints"] == list(spec.action_joint_names)
    assert set(model["action_joints"]) <= joint_names
    assert {c["driver"] for c in model["coupled"]} <= set(model["action_joints"])
    visuals = [v for link in model["links"] for v in link["visuals"]]
    assert len(visuals) >= 8 and all(len(v["color"]) == 4 for v in visuals)


def test_mesh_blobs_decode_to_the_mesh_files() -> None:
    _, meshes = robot_model("panda")
    for mesh_id, ref in list(meshes.items())[:3]:
        blob = mesh_blob("panda", mesh_id)
        vertices, triangles = MESH_HEADER.unpack_from(blob)
        assert len(blob) == MESH_HEADER.size + 12 * vertices + 12 * triangles
        positions = np.frombuffer(blob, "<f4", 3 * vertices, MESH_HEADER.size).reshape(-1, 3)
        indices = np.frombuffer(blob, "<u4", 3 * triangles, MESH_HEADER.size + 12 * vertices)
        assert indices.max() < vertices
        original = trimesh.load(str(ref.path), force="mesh")
        np.testing.assert_allclose(positions.min(axis=0), original.bounds[0], atol=1e-5)
        np.testing.assert_allclose(positions.max(axis=0), original.bounds[1], atol=1e-5)
    with pytest.raises(KeyError):
        mesh_blob("panda", "m9999")
    assert struct.calcsize("<II") == MESH_HEADER.size
