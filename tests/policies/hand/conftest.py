"""The hand-policy tests share the sim tests' workcells (`tests/sim/conftest.py`)."""

from tests.sim.conftest import workcell  # noqa: F401  (a pytest fixture, used by name)
