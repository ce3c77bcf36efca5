"""The closed set of errors the client library raises. Catch :class:`ClientError` for all of
them."""

from __future__ import annotations


class ClientError(Exception):
    """Root of every error raised by ``clients``."""


class ConnectError(ClientError):
    """The WebSocket could not be opened or the handshake (hello -> welcome) did not complete."""


class AuthRejected(ConnectError):
    """The server refused the token (close code AUTH_FAILED) or the session does not exist."""

    def __init__(self, message: str, close_code: int | None = None) -> None:
        super().__init__(message)
        self.close_code = close_code


class ConnectionLost(ClientError):
    """The connection is gone and could not be (or may not be) resumed.

    ``close_code``/``close_reason`` are the server's when it sent a close frame, ``None`` for a
    dropped transport.
    """

    def __init__(self, message: str, close_code: int | None = None, close_reason: str = "") -> None:
        super().__init__(message)
        self.close_code = close_code
        self.close_reason = close_reason


class ServerReportedError(ClientError):
    """The server sent a fatal ``error`` message (e.g. its session worker crashed)."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(f"{code}: {message}")
        self.code = code


class ClientProtocolError(ClientError):
    """The server sent something this client cannot read (a protocol mismatch or a server bug)."""


class RestError(ClientError):
    """A REST call failed: transport error (``status`` None) or a non-2xx answer."""

    def __init__(self, message: str, status: int | None = None, detail: object = None) -> None:
        super().__init__(message)
        self.status = status
        self.detail = detail


class ClientTimeout(ClientError):
    """Waiting for a state, event or pong took longer than the caller allowed."""


class InvalidInput(ClientError):
    """The caller asked to send something the protocol does not allow (e.g. trigger 1.5)."""
