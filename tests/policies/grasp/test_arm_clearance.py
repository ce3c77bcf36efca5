import os

import numpy as np
import pinocchio as pin
import pytest

from policies.errors import PolicyInputError
from policies.grasp.arm_clearance import DEFAULT_LINKS, ArmTableClearance
from sim.robots.specs import get_robot_spec
from sim.teleop.ik import ArmIK

# Converged IK of a palm-down grasp of held-out box_03 close to the robot (seed 3 of `tandem eval
# grasp`): the simulator stopped the approach with link5 pressing on the table.
FOLDED_ONTO_TABLE = np.array([-1.07, 1.23, 0.4, 0.75, -1.07, -1.52, -0.59])


@pytest.fixture(scope="module")
def ik() -> ArmIK:
    return ArmIK(get_robot_spec("xarm7_ability"))


@pytest.fixture(scope="module")
def clearance(ik: ArmIK) -> ArmTableClearance:
    return ArmTableClearance(ik)


def _oracle_lowest(ik: ArmIK, q: np.ndarray) -> float:
    """The same question answered by Pinocchio's own collision model (meshes loaded by coal)."""
    geometry = pin.buildGeomFromUrdf(
        ik.model, ik.spec.urdf_path, pin.COLLISION,
        package_dirs=[os.path.dirname(ik.spec.urdf_path)],
    )
    data, geometry_data = ik.model.createData(), pin.GeometryData(geometry)
    pin.updateGeometryPlacements(ik.model, data, geometry, geometry_data, q)
    lowest = np.inf
    for index, item in enumerate(geometry.geometryObjects):
        if ik.model.frames[item.parentFrame].name not in DEFAULT_LINKS:
            continue
        placement = geometry_data.oMg[index]
        vertices = np.asarray(item.geometry.vertices())
        world = vertices @ placement.rotation.T + placement.translation
        lowest = min(lowest, float(world[:, 2].min()))
    return lowest


def test_lowest_point_matches_pinocchios_collision_geometry(
    ik: ArmIK, clearance: ArmTableClearance
) -> None:
    rng = np.random.default_rng(0)
    lower, upper = np.maximum(ik.lower, -np.pi), np.minimum(ik.upper, np.pi)
    for q in [FOLDED_ONTO_TABLE, *rng.uniform(lower, upper, (4, len(lower)))]:
        assert clearance.lowest_point(q) == pytest.approx(_oracle_lowest(ik, q), abs=1e-6)


def test_rest_pose_clears_the_table_and_a_folded_arm_does_not(
    ik: ArmIK, clearance: ArmTableClearance
) -> None:
    assert clearance.lowest_point(np.asarray(ik.spec.rest_arm_q)) > 0.1
    assert clearance.lowest_point(FOLDED_ONTO_TABLE) < -0.05


def test_bad_input_is_a_clear_error(ik: ArmIK, clearance: ArmTableClearance) -> None:
    with pytest.raises(PolicyInputError, match="shape"):
        clearance.lowest_point(np.zeros(3))
    with pytest.raises(PolicyInputError, match="none of the links"):
        ArmTableClearance(ik, links=("no_such_link",))
