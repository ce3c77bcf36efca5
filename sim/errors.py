"""The one exception root of the `sim` package, and the errors the workcell raises."""


class SimError(Exception):
    """Root of every error raised on purpose by `sim` (and its `sim.teleop` sub-package)."""


class UnknownRobotError(SimError, KeyError):
    """A robot name that Tandem does not know."""

    def __str__(self) -> str:  # KeyError would repr() the message; keep it readable.
        return str(self.args[0]) if self.args else ""


class UnknownTaskError(SimError, KeyError):
    """A task name that Tandem does not know."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class InvalidActionError(SimError, ValueError):
    """An action of the wrong shape or with non-finite entries."""


class NonFiniteStateError(SimError):
    """The physics state became NaN or infinite; the episode cannot continue."""


class WorkcellClosedError(SimError):
    """The workcell was used after `close()`."""


class InvalidStateError(SimError, ValueError):
    """A saved state that does not belong to this workcell (wrong task, robot or layout)."""
