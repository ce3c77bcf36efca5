"""TandemSettings: TANDEM_* environment variables, nested limits, derived defaults."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import ValidationError

from protocol import Limits
from server.settings import TandemSettings


def test_defaults(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    for name in ("TANDEM_DATA_DIR", "TANDEM_DATABASE_URL", "TANDEM_OBJECT_STORE_URL",
                 "TANDEM_PORT", "TANDEM_HOST"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.chdir(tmp_path)
    settings = TandemSettings()
    assert (settings.host, settings.port) == ("127.0.0.1", 8000)
    assert settings.data_dir == tmp_path / ".tandem" / "data"
    assert settings.database_url == f"sqlite:///{tmp_path / '.tandem' / 'data' / 'tandem.db'}"
    assert settings.object_store_url == str(settings.data_dir)
    assert settings.recordings_dir == settings.data_dir / "recordings"
    assert settings.protocol_limits == Limits()
    from policies.switcher.detector import DEFAULT_THRESHOLD

    assert settings.switch_threshold == DEFAULT_THRESHOLD  # Neural Teleop's 0.9


def test_environment_overrides_including_nested_limits(monkeypatch: pytest.MonkeyPatch,
                                                        tmp_path: Path) -> None:
    monkeypatch.setenv("TANDEM_DATA_DIR", str(tmp_path))
    monkeypatch.setenv("TANDEM_PORT", "9001")
    monkeypatch.setenv("TANDEM_DATABASE_URL", "postgresql+psycopg://u@db/tandem")
    monkeypatch.setenv("TANDEM_LIMITS__STALE_INPUT_MS", "150")
    monkeypatch.setenv("TANDEM_MAX_LIVE_SESSIONS", "3")
    monkeypatch.setenv("TANDEM_SWITCH_THRESHOLD", "0.8")
    settings = TandemSettings()
    assert settings.port == 9001 and settings.max_live_sessions == 3
    assert settings.switch_threshold == 0.8
    assert settings.database_url == "postgresql+psycopg://u@db/tandem"
    assert settings.protocol_limits.stale_input_ms == 150.0
    assert settings.protocol_limits.burst == Limits().burst


@pytest.mark.parametrize(("name", "value"), [("TANDEM_PORT", "70000"),
                                             ("TANDEM_LIMITS__BURST", "0"),
                                             ("TANDEM_MAX_LIVE_SESSIONS", "many"),
                                             ("TANDEM_SWITCH_THRESHOLD", "1.0"),
                                             ("TANDEM_SWITCH_THRESHOLD", "0")])
def test_bad_values_are_refused(monkeypatch: pytest.MonkeyPatch, name: str, value: str) -> None:
    monkeypatch.setenv(name, value)
    with pytest.raises(ValidationError):
        TandemSettings()
