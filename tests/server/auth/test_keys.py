"""The key format, its digest, and the key ring over a real database."""

from __future__ import annotations

import uuid
from pathlib import Path

import pytest

from protocol.vocabulary import Role
from server.auth.keyring import TOUCH_INTERVAL_S, KeyRing, Verdict
from server.auth.keys import KEY_PREFIX, ParsedKey, digest_matches, key_digest, new_key, parse_key
from storage.db import Database, get_api_key, list_api_keys, upgrade_database
from storage.errors import NotFoundError

SECRET = b"s" * 16 + b"0123456789abcdef"


@pytest.fixture()
def ring(tmp_path: Path) -> KeyRing:
    url = f"sqlite:///{tmp_path / 'tandem.db'}"
    upgrade_database(url)
    return KeyRing(Database.open(url), SECRET)


def test_a_key_is_prefixed_carries_its_id_and_parses_back() -> None:
    key_id = uuid.uuid4()
    key = new_key(key_id)
    assert key.startswith(KEY_PREFIX) and key_id.hex in key and len(key) == 7 + 32 + 1 + 43
    parsed = parse_key(key)
    assert parsed is not None and parsed.key_id == key_id
    assert parsed.secret not in repr(parsed)  # never the secret in a log line
    assert new_key(key_id) != key  # random


@pytest.mark.parametrize("text", ["", "tandem_", "Bearer x", "tandem_xyz_abc",
                                  f"tandem_{'0' * 32}_{'a' * 42}", f"tandem_{'G' * 32}_{'a' * 43}",
                                  f"tandem_{'0' * 32}_{'a' * 43} ", f"other_{'0' * 32}_{'a' * 43}"])
def test_anything_else_is_no_key(text: str) -> None:
    assert parse_key(text) is None


def test_the_digest_depends_on_secret_id_and_key() -> None:
    key = ParsedKey(uuid.uuid4(), "a" * 43)
    digest = key_digest(SECRET, key)
    assert len(digest) == 64 and key.secret not in digest
    assert digest_matches(SECRET, key, digest)
    assert not digest_matches(SECRET[::-1], key, digest)
    assert not digest_matches(SECRET, ParsedKey(uuid.uuid4(), key.secret), digest)
    assert not digest_matches(SECRET, ParsedKey(key.key_id, "b" * 43), digest)


def test_issue_verify_revoke(ring: KeyRing) -> None:
    issued = ring.issue("alice", Role.OPERATOR)
    assert issued.key not in repr(issued)
    verified = ring.verify(issued.key)
    assert verified.verdict is Verdict.OK and verified.principal is not None
    assert (verified.principal.name, verified.principal.role) == ("alice", Role.OPERATOR)
    assert verified.principal.key_id == str(issued.row.id)
    with ring.database.read() as tx:  # what is stored: a digest, never the key
        row = get_api_key(tx, issued.row.id)
        assert row.digest != issued.key and issued.key.split("_", 2)[2] not in row.digest
        assert row.last_used_at is not None
    forged = issued.key[:-4] + ("AAAA" if not issued.key.endswith("AAAA") else "BBBB")
    assert ring.verify(forged).verdict is Verdict.UNKNOWN
    assert ring.verify(new_key(uuid.uuid4())).verdict is Verdict.UNKNOWN
    assert ring.verify("tandem_nope").verdict is Verdict.MALFORMED
    ring.revoke(issued.row.id)
    assert ring.verify(issued.key).verdict is Verdict.REVOKED
    assert ring.verify(forged).verdict is Verdict.UNKNOWN  # revoked is said to the holder only
    with pytest.raises(NotFoundError):
        ring.revoke(uuid.uuid4())
    assert (ring.count(), ring.count(active_only=True)) == (1, 0)


def test_another_secret_verifies_no_key(ring: KeyRing) -> None:
    issued = ring.issue("admin", Role.ADMIN)
    other = KeyRing(ring.database, SECRET[::-1])
    assert other.verify(issued.key).verdict is Verdict.UNKNOWN


def test_last_use_is_written_once_a_minute(ring: KeyRing, monkeypatch: pytest.MonkeyPatch
                                           ) -> None:
    issued = ring.issue("trent", Role.TRAINER)
    clock = [1000.0]
    monkeypatch.setattr("server.auth.keyring.time.monotonic", lambda: clock[0])
    ring.verify(issued.key)

    def last_used() -> object:
        with ring.database.read() as tx:
            return list_api_keys(tx)[0].last_used_at

    first = last_used()
    clock[0] += TOUCH_INTERVAL_S / 2
    ring.verify(issued.key)
    assert last_used() == first
    clock[0] += TOUCH_INTERVAL_S
    ring.verify(issued.key)
    assert last_used() != first
