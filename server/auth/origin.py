"""Which web pages may open the operator WebSocket: the Origin allow-list.

A browser sends ``Origin`` with every WebSocket handshake and lets any page connect anywhere, so
without this check a page on another site could drive a session whose token it obtained (or
probe the server from inside the lab's network). Allowed: the server's own pages (the Origin's
host and port are the ``Host`` the browser connected to), the origins of
``TANDEM_ALLOWED_ORIGINS``, and no Origin at all: native clients (the bridges, the simulated
operators) send none, and a browser cannot leave it out. ``Origin: null`` (a sandboxed page, a
``file://`` one) is allowed only when ``null`` is in the list.
"""

from __future__ import annotations

from collections.abc import Iterable
from urllib.parse import urlsplit

DEFAULT_PORTS = {"http": 80, "https": 443}


def _authority(host: str, scheme: str) -> str:
    """``host:port`` with the scheme's default port made explicit, lower case."""
    host = host.strip().lower()
    default = DEFAULT_PORTS.get(scheme)
    has_port = host.rsplit(":", 1)[-1].isdigit() and not host.endswith("]")
    return host if has_port or default is None else f"{host}:{default}"


def origin_allowed(origin: str | None, host: str | None, allowed: Iterable[str]) -> bool:
    if origin is None:
        return True
    origin = origin.strip().rstrip("/")
    if origin.lower() in {a.lower() for a in allowed}:
        return True
    if origin == "null":
        return False
    parts = urlsplit(origin)
    if parts.scheme not in DEFAULT_PORTS or not parts.netloc or host is None:
        return False
    return _authority(parts.netloc, parts.scheme) == _authority(host, parts.scheme)
