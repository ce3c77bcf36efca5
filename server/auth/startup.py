"""What the server checks and prepares about access before it accepts a connection.

1. The server secret (`server.auth.secret`): configured and strong, or generated.
2. The first admin key: when the database has no key at all (a first start), one admin key is
   issued and written to ``<data_dir>/admin.key``, readable by its owner only; the log says
   where it is, never what it is. It is not re-created once keys exist, even if all are revoked.
3. Exposure: bound to an address other than loopback with no usable key, the server would be a
   door nobody can open or, worse, one left to whoever finds the next hole: it refuses.

Outside development mode (``TANDEM_DEV=1``) a failed check is `StartupRefused`.
"""

from __future__ import annotations

import ipaddress
import logging
from pathlib import Path

from protocol.vocabulary import Role
from server.auth.errors import StartupRefused
from server.auth.files import write_private
from server.auth.keyring import KeyRing
from server.auth.limiter import FailureLimiter
from server.auth.middleware import AuthGate
from server.auth.secret import server_secret
from server.settings import TandemSettings
from storage.db import Database

log = logging.getLogger(__name__)
ADMIN_KEY_FILE = "admin.key"
FIRST_ADMIN_NAME = "admin"


def admin_key_path(data_dir: Path) -> Path:
    return data_dir / ADMIN_KEY_FILE


def is_loopback(host: str) -> bool:
    if host.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False  # a host name: whatever it resolves to, it is not known to be loopback


def bootstrap_admin_key(settings: TandemSettings, keyring: KeyRing) -> Path | None:
    """Issue the first admin key if there is no key at all; the file it is in, or None."""
    if keyring.count() > 0:
        return None
    issued = keyring.issue(FIRST_ADMIN_NAME, Role.ADMIN)
    path = admin_key_path(settings.data_dir)
    write_private(path, issued.key + "\n")
    log.warning("created the first admin key (id %s); it is in %s, readable by you only. "
                "Use it as 'Authorization: Bearer <key>' or TANDEM_API_KEY, and make other "
                "keys with `tandem keys create`", issued.row.id, path)
    return path


def check_exposure(settings: TandemSettings, keyring: KeyRing) -> None:
    if is_loopback(settings.host) or keyring.count(active_only=True) > 0:
        return
    message = (f"bound to {settings.host}, a non-loopback address, with no active API key: "
               "create one with `tandem keys create --role admin --name NAME` first")
    if not settings.dev:
        raise StartupRefused(message)
    log.warning("development mode: %s", message)


def prepare_auth(settings: TandemSettings, database: Database, secret: bytes | None = None
                 ) -> AuthGate:
    """Blocking (database and files): run it in a thread."""
    keyring = KeyRing(database, server_secret(settings) if secret is None else secret)
    bootstrap_admin_key(settings, keyring)
    check_exposure(settings, keyring)
    return AuthGate(keyring, FailureLimiter(settings.auth_failures_per_minute))
