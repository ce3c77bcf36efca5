"""Control logs built by hand: the server's control events as a simulated operator hears them."""

from __future__ import annotations

from clients.sim_operator.control import ControlLog


def control_log(*changes: tuple[str, str, str, str]) -> ControlLog:
    """A log of (source, trigger, state, previous_state) changes, one a second."""
    log = ControlLog()
    for i, (source, trigger, state, previous) in enumerate(changes):
        log.record({"source": source, "trigger": trigger, "state": state,
                    "previous_state": previous, "signal": "x"}, float(i))
    return log
