"""The session's control modes, one class each, behind one contract (`modes.base`)."""

from __future__ import annotations

from collections.abc import Mapping

from server.arbiter import rules_for
from server.worker.modes.assisted import AssistedMode, AssistManualMode, AssistNeuralMode
from server.worker.modes.autonomy import AutonomyMode
from server.worker.modes.base import (
    ActionResult,
    Control,
    ControlMode,
    ModeError,
    Proposal,
    StepInput,
)
from server.worker.modes.copilot import CopilotMode
from server.worker.modes.teleop import TeleopMode

MODES: Mapping[str, type[ControlMode]] = {
    mode.name: mode for mode in (TeleopMode, AssistManualMode, AssistNeuralMode, CopilotMode,
                                  AutonomyMode)}


def mode_class(name: str) -> type[ControlMode]:
    """The class of mode `name`; `UnknownModeError` for a mode the arbiter has no table for."""
    rules_for(name)  # the arbiter's error names the modes it has
    try:
        return MODES[name]
    except KeyError:
        raise ModeError(f"mode {name!r} has an arbiter table but no mode class") from None


__all__ = [
    "MODES",
    "ActionResult",
    "AssistManualMode",
    "AssistNeuralMode",
    "AssistedMode",
    "AutonomyMode",
    "Control",
    "ControlMode",
    "CopilotMode",
    "ModeError",
    "Proposal",
    "StepInput",
    "TeleopMode",
    "mode_class",
]
