"""Fixtures the task-policy tests share: the arm's kinematics (built once: Pinocchio loads the
URDF) and the sim tests' workcells (`tests/sim/conftest.py`)."""

from __future__ import annotations

import pytest

from policies.task.arm_space import ArmSpace
from tests.sim.conftest import workcell  # noqa: F401  (a pytest fixture, used by name)


@pytest.fixture(scope="session")
def arm() -> ArmSpace:
    """The xArm7's `ArmSpace`."""
    return ArmSpace("xarm7_ability")
