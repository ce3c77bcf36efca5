"""Shared fixtures: an independent forward-kinematics oracle (SAPIEN) for the teleop tests."""

from __future__ import annotations

import numpy as np
import pytest

from sim.robots.specs import RobotSpec, get_robot_spec
from sim.teleop.transforms import make_pose, quaternion_to_matrix


class SapienForwardKinematics:
    """Forward kinematics read from a SAPIEN articulation: an oracle that shares no code with
    Pinocchio (URDF parser, joint conventions, pose composition are all SAPIEN's own)."""

    def __init__(self, spec: RobotSpec) -> None:
        import sapien

        self.spec = spec
        # The render system on SAPIEN's "cpu" device, the one every Workcell with a camera uses:
        # SAPIEN 3 allows one render device per process, and a bare `sapien.Scene()` would pick
        # another one and break camera rendering for every later test in the same process.
        self._scene = sapien.Scene(
            [sapien.physx.PhysxCpuSystem(), sapien.render.RenderSystem(sapien.Device("cpu"))]
        )
        loader = self._scene.create_urdf_loader()
        loader.fix_root_link = True
        self._robot = loader.load(spec.urdf_path)
        self._joint_names = [joint.name for joint in self._robot.get_active_joints()]
        self._arm_index = [self._joint_names.index(name) for name in spec.arm_joint_names]
        self._links = {link.name: link for link in self._robot.get_links()}

    def link_pose(self, arm_q: np.ndarray, link: str | None = None) -> np.ndarray:
        """4x4 pose of `link` (default: the EE link) in the robot base frame at arm joints
        `arm_q`."""
        qpos = np.zeros(len(self._joint_names), dtype=np.float32)
        qpos[self._arm_index] = arm_q
        self._robot.set_qpos(qpos)
        base = self._robot.get_root_pose()
        pose = base.inv() * self._links[link or self.spec.ee_link].entity_pose
        return make_pose(quaternion_to_matrix(np.asarray(pose.q)), np.asarray(pose.p))


@pytest.fixture(scope="session", params=["xarm7_ability", "panda"])
def robot_name(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture(scope="session")
def sapien_fk_cache() -> dict[str, SapienForwardKinematics]:
    return {}


@pytest.fixture()
def sapien_fk(
    robot_name: str, sapien_fk_cache: dict[str, SapienForwardKinematics]
) -> SapienForwardKinematics:
    if robot_name not in sapien_fk_cache:
        sapien_fk_cache[robot_name] = SapienForwardKinematics(get_robot_spec(robot_name))
    return sapien_fk_cache[robot_name]
