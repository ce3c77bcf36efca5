"""Does the arm itself stay above the table at a joint configuration?

The grasp policy's table test (`policies.grasp.reach.table_clear`) bounds the *hand*; converged
IK (`reach.solve_pose`) knows joint limits but no geometry. For palm-down grasps close to the
robot the xArm7 reaches the pose with its elbow-wrist links (link5/link6) folded down onto the
table: on held-out seed 3 of `tandem eval grasp`, shared mode, box_03 failed 3 of 5 trials that
way (the palm stopped 6 cm above the grasp with link5 pressing on the table; the scorer, which
sees only the hand and the cloud, had rated them 0.92-0.93).

This test puts the vertices of the arm links' collision meshes (read from the robot's URDF, the
same meshes the simulator collides) through Pinocchio forward kinematics and reports the lowest
one in the robot base frame (the base stands on the table: table top z = 0).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from policies.errors import PolicyInputError
from sim.teleop.ik import ArmIK

# The links that can reach down to the table. link_base and link1 stand on it by design; the
# hand is covered by `policies.grasp.hand_geometry`'s keypoints.
DEFAULT_LINKS: tuple[str, ...] = ("link2", "link3", "link4", "link5", "link6", "link7")


def _obj_vertices(path: Path) -> np.ndarray:
    rows = [line.split()[1:4] for line in path.read_text().splitlines() if line.startswith("v ")]
    if not rows:
        raise PolicyInputError(f"collision mesh {path} has no vertices")
    return np.asarray(rows, dtype=np.float64)


def _origin(element: ET.Element | None) -> np.ndarray:
    transform = np.eye(4)
    if element is not None:
        transform[:3, :3] = Rotation.from_euler(
            "xyz", [float(v) for v in element.get("rpy", "0 0 0").split()]
        ).as_matrix()
        transform[:3, 3] = [float(v) for v in element.get("xyz", "0 0 0").split()]
    return transform


def link_collision_vertices(urdf_path: str, links: Sequence[str]) -> dict[str, np.ndarray]:
    """Per link, the convex-hull vertices (N, 3) of its collision meshes in the link frame.
    The hull keeps every vertex that can be a link's lowest point, at a tenth of the count."""
    root = ET.parse(urdf_path).getroot()
    base = Path(urdf_path).parent
    out: dict[str, np.ndarray] = {}
    for link in links:
        element = root.find(f"link[@name='{link}']")
        if element is None:
            raise PolicyInputError(f"{urdf_path} has no link {link!r}")
        parts = []
        for collision in element.findall("collision"):
            mesh = collision.find("geometry/mesh")
            if mesh is None:
                continue  # primitive shapes do not occur on these arms' links
            vertices = _obj_vertices(base / mesh.get("filename", ""))
            transform = _origin(collision.find("origin"))
            parts.append(vertices @ transform[:3, :3].T + transform[:3, 3])
        if not parts:
            raise PolicyInputError(f"{urdf_path}: link {link!r} has no collision mesh")
        points = np.concatenate(parts)
        out[link] = points[ConvexHull(points).vertices]
    return out


class ArmTableClearance:
    """Lowest point of the arm's links for a robot, from its `ArmIK` model."""

    def __init__(self, ik: ArmIK, links: Sequence[str] = DEFAULT_LINKS) -> None:
        self.model = ik.model
        self._data = self.model.createData()
        names = {frame.name for frame in self.model.frames}
        self._links = [link for link in links if link in names]
        if not self._links:
            raise PolicyInputError(f"none of the links {list(links)} is in the arm model")
        self._frame_ids = [self.model.getFrameId(link) for link in self._links]
        vertices = link_collision_vertices(ik.spec.urdf_path, self._links)
        self._vertices = [vertices[link] for link in self._links]

    def lowest_point(self, arm_q: np.ndarray) -> float:
        """Minimum z (m, robot base frame) over the arm links' collision meshes at `arm_q`."""
        q = np.asarray(arm_q, dtype=np.float64)
        if q.shape != (self.model.nq,):
            raise PolicyInputError(f"arm_q must have shape ({self.model.nq},), got {q.shape}")
        pin.framesForwardKinematics(self.model, self._data, q)
        lowest = np.inf
        for frame_id, vertices in zip(self._frame_ids, self._vertices, strict=True):
            placement = self._data.oMf[frame_id]
            z = vertices @ placement.rotation[2] + placement.translation[2]
            lowest = min(lowest, float(z.min()))
        return lowest
