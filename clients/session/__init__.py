"""The Python client library for Tandem's operator protocol.

- :class:`SessionClient` — one operator connection (asyncio WebSocket): hello/welcome, inputs with
  automatic ``seq``/``t``, latest state and queued events, ping RTT, resume, JSON or binary codec.
- :class:`SessionsApi` — REST helper to create, start, pause, reset, end and inspect sessions.
- :mod:`clients.session.errors` — every error is a :class:`ClientError`.
"""

from clients.session.client import TERMINAL_CLOSE_CODES, ClientOptions, SessionClient
from clients.session.errors import (
    AuthRejected,
    ClientError,
    ClientProtocolError,
    ClientTimeout,
    ConnectError,
    ConnectionLost,
    InvalidInput,
    RestError,
    ServerReportedError,
)
from clients.session.rest import SessionsApi, session_credentials
from clients.session.stats import ClientStats, Percentiles, RoundTripSamples
from clients.session.urls import http_base, operator_ws_url

__all__ = [
    "TERMINAL_CLOSE_CODES",
    "AuthRejected",
    "ClientError",
    "ClientOptions",
    "ClientProtocolError",
    "ClientStats",
    "ClientTimeout",
    "ConnectError",
    "ConnectionLost",
    "InvalidInput",
    "Percentiles",
    "RestError",
    "RoundTripSamples",
    "ServerReportedError",
    "SessionClient",
    "SessionsApi",
    "http_base",
    "operator_ws_url",
    "session_credentials",
]
