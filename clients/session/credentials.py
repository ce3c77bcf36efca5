"""The API key a client sends over REST: given explicitly, else ``TANDEM_API_KEY``.

Every REST helper of the clients (`SessionsApi`, the bridges' calibration store) and every
command built on them takes the key this way, so one ``export TANDEM_API_KEY=...`` serves them
all; a ``--api-key`` flag wins over it (but shows in ``ps``: the variable is the better place).
The operator WebSocket does not use it: it takes the session's own operator token.
"""

from __future__ import annotations

import os

API_KEY_ENV = "TANDEM_API_KEY"


def resolve_api_key(explicit: str | None = None) -> str | None:
    """``explicit`` if given, else ``TANDEM_API_KEY`` (None when neither is set)."""
    if explicit:
        return explicit.strip()
    from_env = os.environ.get(API_KEY_ENV, "").strip()
    return from_env or None


def auth_headers(api_key: str | None) -> dict[str, str]:
    """``Authorization: Bearer <key>`` for the resolved key, or nothing."""
    key = resolve_api_key(api_key)
    return {"Authorization": f"Bearer {key}"} if key else {}
