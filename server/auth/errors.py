"""The one error of the auth package: a configuration the server will not start with."""

from __future__ import annotations

from server.errors import ServerError


class StartupRefused(ServerError):
    """The server would be open to anyone, or its keys' digests forgeable; the message says what
    to change (``TANDEM_DEV=1`` overrides it on a development machine)."""
