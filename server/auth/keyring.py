"""The server's API keys: issue, verify, list, revoke (blocking; the server calls it in threads).

Verification is a primary-key lookup and one HMAC: the key carries its id. A key's last use is
written at most once a minute per key and process (`TOUCH_INTERVAL_S`), so that a busy client
does not turn every request into a database write.
"""

from __future__ import annotations

import enum
import threading
import time
import uuid
from dataclasses import dataclass

from protocol.vocabulary import Role
from server.auth.keys import digest_matches, key_digest, new_key, parse_key
from server.auth.principal import Principal
from storage.db import (
    ApiKey,
    Database,
    count_api_keys,
    create_api_key,
    find_api_key,
    list_api_keys,
    revoke_api_key,
    touch_api_key,
)
from storage.db.ids import new_id

TOUCH_INTERVAL_S = 60.0


class Verdict(enum.Enum):
    OK = "ok"
    MALFORMED = "malformed"
    UNKNOWN = "unknown"
    REVOKED = "revoked"


@dataclass(frozen=True)
class Verification:
    verdict: Verdict
    principal: Principal | None = None


@dataclass(frozen=True)
class IssuedKey:
    """A new key: its row and the key itself, which exists nowhere else once shown."""

    row: ApiKey
    key: str

    def __repr__(self) -> str:
        return f"IssuedKey(id={self.row.id}, name={self.row.name!r}, role={self.row.role})"


class KeyRing:
    def __init__(self, database: Database, server_secret: bytes) -> None:
        self.database = database
        self._secret = server_secret
        self._touched: dict[uuid.UUID, float] = {}
        self._lock = threading.Lock()

    def issue(self, name: str, role: Role | str) -> IssuedKey:
        key_id = new_id()
        key = new_key(key_id)
        parsed = parse_key(key)
        assert parsed is not None  # new_key writes the format parse_key reads
        with self.database.transaction() as tx:
            row = create_api_key(tx, name=name, role=role, key_id=key_id,
                                 digest=key_digest(self._secret, parsed))
        return IssuedKey(row, key)

    def verify(self, key: str) -> Verification:
        parsed = parse_key(key)
        if parsed is None:
            return Verification(Verdict.MALFORMED)
        with self.database.read() as tx:
            row = find_api_key(tx, parsed.key_id)
        if row is None or not digest_matches(self._secret, parsed, row.digest):
            return Verification(Verdict.UNKNOWN)
        if not row.active:  # said only to whoever holds the real key
            return Verification(Verdict.REVOKED)
        self._touch(row.id)
        return Verification(Verdict.OK, Principal(str(row.id), row.name, row.role))

    def _touch(self, key_id: uuid.UUID) -> None:
        now = time.monotonic()
        with self._lock:
            last = self._touched.get(key_id)
            if last is not None and now - last < TOUCH_INTERVAL_S:
                return
            self._touched[key_id] = now
        with self.database.transaction() as tx:
            touch_api_key(tx, key_id)

    def keys(self, *, include_revoked: bool = True) -> list[ApiKey]:
        with self.database.read() as tx:
            return list_api_keys(tx, include_revoked=include_revoked)

    def revoke(self, key_id: uuid.UUID | str) -> ApiKey:
        """`NotFoundError` for an unknown id; revoking twice is no error."""
        with self.database.transaction() as tx:
            return revoke_api_key(tx, key_id)

    def count(self, *, active_only: bool = False) -> int:
        with self.database.read() as tx:
            return count_api_keys(tx, active_only=active_only)
