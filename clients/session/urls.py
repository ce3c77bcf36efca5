"""Server addresses: one base URL (``http://host:port``) gives both the REST and WebSocket roots."""

from __future__ import annotations

from urllib.parse import quote, urlsplit, urlunsplit

from clients.session.errors import ClientError

API_PREFIX = "/api/v1"
_WS_FOR_HTTP = {"http": "ws", "https": "wss", "ws": "ws", "wss": "wss"}
_HTTP_FOR_WS = {"ws": "http", "wss": "https", "http": "http", "https": "https"}


def _split(base_url: str) -> tuple[str, str, str]:
    parts = urlsplit(base_url.strip())
    if parts.scheme not in _WS_FOR_HTTP or not parts.netloc:
        raise ClientError(
            f"server URL {base_url!r} must look like http://host:port (or https, ws, wss)"
        )
    return parts.scheme, parts.netloc, parts.path.rstrip("/")


def http_base(base_url: str) -> str:
    """``http(s)://host:port[/prefix]`` for REST calls, whatever scheme the caller gave."""
    scheme, netloc, path = _split(base_url)
    return urlunsplit((_HTTP_FOR_WS[scheme], netloc, path, "", ""))


def operator_ws_url(base_url: str, session_id: str) -> str:
    """The operator WebSocket endpoint of ``session_id`` on the server at ``base_url``."""
    if not session_id:
        raise ClientError("session_id must not be empty")
    scheme, netloc, path = _split(base_url)
    endpoint = f"{path}{API_PREFIX}/sessions/{quote(session_id, safe='')}/operator"
    return urlunsplit((_WS_FOR_HTTP[scheme], netloc, endpoint, "", ""))
