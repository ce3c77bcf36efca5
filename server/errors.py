"""The one exception root of the `server` package and the errors its services raise.

REST routes translate these into HTTP status codes (see `server.api.errors`); nothing else is
allowed to escape a route as an HTTP 500 on purpose.
"""

from __future__ import annotations


class ServerError(Exception):
    """Root of every error `server` raises on purpose."""


class SessionNotFound(ServerError, KeyError):
    """No session with that id."""

    def __str__(self) -> str:  # KeyError would repr() the message; keep it readable.
        return str(self.args[0]) if self.args else ""


class InvalidSessionState(ServerError):
    """The request does not fit the session's current lifecycle state (e.g. start after end)."""


class CapacityExceeded(ServerError):
    """The server already runs as many live sessions as it is configured for."""


class WorkerStartTimeout(ServerError):
    """A session worker did not report ready within `worker_start_timeout_s`."""


class WorkerFailed(ServerError):
    """A session worker exited unexpectedly or reported a fatal error."""


class SettingsError(ServerError, ValueError):
    """A setting that cannot work (e.g. a data directory that is a file)."""
