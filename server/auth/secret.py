"""The server secret that keys the API keys' digests (`server.auth.keys`).

``TANDEM_SECRET`` when it is set: 32 characters at least and not a placeholder, else the server
refuses to start. Unset, the embedded default generates one on first start into
``<data_dir>/secret`` (0600) and reuses it, so `make run` and the tests need nothing; a secret
file that others may read is refused like a weak secret. ``TANDEM_DEV=1`` lets a weak one
through with a warning, for a developer's own machine.
"""

from __future__ import annotations

import logging
import secrets
from pathlib import Path

from server.auth.errors import StartupRefused
from server.auth.files import readable_by_others, write_private
from server.settings import TandemSettings

log = logging.getLogger(__name__)
MIN_SECRET_LENGTH = 32
SECRET_FILE = "secret"
PLACEHOLDERS = frozenset({"changeme", "change-me", "secret", "tandem", "password", "dev",
                          "development", "test", "default", "example"})


def secret_path(settings: TandemSettings) -> Path:
    return settings.data_dir / SECRET_FILE


def weakness(secret: str) -> str | None:
    """Why this secret is too weak to key digests with, or None."""
    if not secret.strip():
        return "it is empty"
    if secret.strip().lower() in PLACEHOLDERS:
        return "it is a placeholder"
    if len(secret) < MIN_SECRET_LENGTH:
        return f"it has {len(secret)} characters, fewer than {MIN_SECRET_LENGTH}"
    if len(set(secret)) < 8:
        return "it repeats a few characters (not random)"
    return None


def server_secret(settings: TandemSettings) -> bytes:
    """The secret in force; generated into the data directory when none is configured.
    `StartupRefused` for a weak one (outside development mode)."""
    if settings.secret is not None:
        return _checked(settings.secret.get_secret_value(), "TANDEM_SECRET", settings.dev)
    path = secret_path(settings)
    if not path.exists():
        write_private(path, secrets.token_urlsafe(48) + "\n")
        log.warning("generated the server secret in %s (set TANDEM_SECRET to choose one; "
                    "servers sharing a database must share it)", path)
    if readable_by_others(path) and not settings.dev:
        raise StartupRefused(f"{path} is readable by others: chmod 600 it (or set TANDEM_SECRET)")
    return _checked(path.read_text().strip(), str(path), settings.dev)


def _checked(secret: str, where: str, dev: bool) -> bytes:
    reason = weakness(secret)
    if reason is not None:
        if not dev:
            raise StartupRefused(
                f"the server secret ({where}) is too weak: {reason}. Set TANDEM_SECRET to "
                f"{MIN_SECRET_LENGTH}+ random characters, e.g. `python -c 'import secrets; "
                f"print(secrets.token_urlsafe(48))'` (or TANDEM_DEV=1 on a development machine)")
        log.warning("development mode: using a weak server secret (%s): %s", where, reason)
    return secret.encode()
