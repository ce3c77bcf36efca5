"""The API key format and its digest.

A key reads ``tandem_<key id>_<secret>``: the prefix makes a leaked key recognisable (secret
scanners, a reviewer's eye), the key id (a UUID in hex) is how the server finds its row without
scanning, and the secret is 256 random bits (`secrets.token_urlsafe`). The database holds only
``HMAC-SHA256(server secret, key id ":" secret)``: a copy of the database alone yields no key,
and HMAC is enough (no slow hash) because the secret is random, not a password someone chose.
"""

from __future__ import annotations

import hashlib
import hmac
import re
import secrets
import uuid
from dataclasses import dataclass

KEY_PREFIX = "tandem_"
SECRET_BYTES = 32
_KEY = re.compile(rf"^{KEY_PREFIX}([0-9a-f]{{32}})_([A-Za-z0-9_-]{{43}})$")


@dataclass(frozen=True)
class ParsedKey:
    """A key split into the id it is looked up by and the secret its digest covers."""

    key_id: uuid.UUID
    secret: str = ""

    def __repr__(self) -> str:  # never the secret, should one of these reach a log
        return f"ParsedKey(key_id={self.key_id})"


def new_key(key_id: uuid.UUID) -> str:
    return f"{KEY_PREFIX}{key_id.hex}_{secrets.token_urlsafe(SECRET_BYTES)}"


def parse_key(text: str) -> ParsedKey | None:
    """The key's parts, or None for anything that is not a key of this format."""
    match = _KEY.fullmatch(text)
    if match is None:
        return None
    return ParsedKey(uuid.UUID(hex=match.group(1)), match.group(2))


def key_digest(server_secret: bytes, key: ParsedKey) -> str:
    message = f"{key.key_id.hex}:{key.secret}".encode()
    return hmac.new(server_secret, message, hashlib.sha256).hexdigest()


def digest_matches(server_secret: bytes, key: ParsedKey, stored: str) -> bool:
    return hmac.compare_digest(key_digest(server_secret, key), stored)
