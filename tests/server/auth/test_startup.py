"""What the server checks before it serves: the secret, the first admin key, its exposure."""

from __future__ import annotations

import logging
import os
import stat
from pathlib import Path

import pytest

from protocol.vocabulary import Role
from server.auth.errors import StartupRefused
from server.auth.keyring import KeyRing, Verdict
from server.auth.secret import MIN_SECRET_LENGTH, secret_path, server_secret, weakness
from server.auth.startup import (
    admin_key_path,
    bootstrap_admin_key,
    check_exposure,
    is_loopback,
    prepare_auth,
)
from server.settings import TandemSettings
from storage.db import Database, upgrade_database

STRONG = "Kt7N-q8Zp-2wXv-9LmB-4sRd-7YhC-1aFe-6Gj"


def settings(tmp_path: Path, **overrides: object) -> TandemSettings:
    return TandemSettings(data_dir=tmp_path, **overrides)  # type: ignore[arg-type]


def database(config: TandemSettings) -> Database:
    assert config.database_url is not None
    upgrade_database(config.database_url)
    return Database.open(config.database_url)


@pytest.mark.parametrize(("secret", "why"), [
    ("", "empty"), ("   ", "empty"), ("changeme", "placeholder"), ("SECRET", "placeholder"),
    ("x" * 31, "fewer than 32"), ("ab" * 20, "repeats"), (STRONG, None)])
def test_weak_secrets(secret: str, why: str | None) -> None:
    reason = weakness(secret)
    assert (reason is None) if why is None else (reason is not None and why in reason)


def test_a_configured_secret_must_be_strong_outside_development(tmp_path: Path) -> None:
    with pytest.raises(StartupRefused, match="too weak.*TANDEM_DEV"):
        server_secret(settings(tmp_path, secret="short"))
    assert server_secret(settings(tmp_path, secret="short", dev=True)) == b"short"
    assert server_secret(settings(tmp_path, secret=STRONG)) == STRONG.encode()
    assert not secret_path(settings(tmp_path)).exists()  # nothing generated when configured


def test_without_one_a_secret_is_generated_once_and_private(tmp_path: Path) -> None:
    config = settings(tmp_path)
    first = server_secret(config)
    path = secret_path(config)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert len(first) >= MIN_SECRET_LENGTH and server_secret(config) == first
    os.chmod(path, 0o644)
    with pytest.raises(StartupRefused, match="readable by others"):
        server_secret(config)
    assert server_secret(settings(tmp_path, dev=True)) == first


def test_the_first_start_writes_one_admin_key_and_logs_only_where(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    config = settings(tmp_path)
    ring = KeyRing(database(config), server_secret(config))
    with caplog.at_level(logging.WARNING, logger="server.auth.startup"):
        path = bootstrap_admin_key(config, ring)
    assert path == admin_key_path(tmp_path) and stat.S_IMODE(path.stat().st_mode) == 0o600
    key = path.read_text().strip()
    verified = ring.verify(key)
    assert verified.principal is not None and verified.principal.role is Role.ADMIN
    assert str(path) in caplog.text and key not in caplog.text
    assert key.split("_", 2)[2] not in caplog.text
    assert bootstrap_admin_key(config, ring) is None  # once
    ring.revoke(verified.principal.key_id)
    assert bootstrap_admin_key(config, ring) is None  # not again once keys existed
    assert ring.verify(key).verdict is Verdict.REVOKED


@pytest.mark.parametrize(("host", "loopback"), [
    ("127.0.0.1", True), ("127.0.1.1", True), ("::1", True), ("[::1]", True),
    ("localhost", True), ("0.0.0.0", False), ("::", False), ("10.0.0.5", False),
    ("tandem.lab", False)])
def test_loopback(host: str, loopback: bool) -> None:
    assert is_loopback(host) is loopback


def test_exposed_without_an_active_key_is_refused(tmp_path: Path,
                                                  caplog: pytest.LogCaptureFixture) -> None:
    config = settings(tmp_path, host="0.0.0.0")
    ring = KeyRing(database(config), server_secret(config))
    with pytest.raises(StartupRefused, match="non-loopback address, with no active API key"):
        check_exposure(config, ring)
    check_exposure(settings(tmp_path, host="127.0.0.1"), ring)  # loopback: fine
    with caplog.at_level(logging.WARNING):
        check_exposure(settings(tmp_path, host="0.0.0.0", dev=True), ring)
    assert "development mode" in caplog.text
    issued = ring.issue("admin", Role.ADMIN)
    check_exposure(config, ring)
    ring.revoke(issued.row.id)
    with pytest.raises(StartupRefused):
        check_exposure(config, ring)


def test_prepare_auth_bootstraps_then_checks(tmp_path: Path) -> None:
    config = settings(tmp_path, host="0.0.0.0", auth_failures_per_minute=7)
    gate = prepare_auth(config, database(config))  # the first start issues a key: not exposed
    assert gate.limiter.limit == 7 and admin_key_path(tmp_path).is_file()
