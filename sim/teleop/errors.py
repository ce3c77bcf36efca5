"""Errors raised on purpose by the teleop kinematics (`sim.teleop`)."""

from __future__ import annotations

from sim.errors import SimError


class TeleopError(SimError):
    """Root of every error raised on purpose by `sim.teleop`."""


class InvalidPoseError(TeleopError, ValueError):
    """A pose that is not a finite 4x4 rigid transform (wrong shape, NaN, non-orthonormal)."""


class InvalidJointsError(TeleopError, ValueError):
    """A joint vector of the wrong shape, with non-finite entries, or far outside its limits."""


class InvalidKeypointsError(TeleopError, ValueError):
    """A hand-keypoint array of the wrong shape or with non-finite entries."""


class IKSolveError(TeleopError):
    """The differential-IK quadratic program returned no solution."""


class ClutchNotEngagedError(TeleopError):
    """The clutch mapping was asked for a target before it was ever engaged."""
