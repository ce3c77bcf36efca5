"""TANDEM_RETRAIN__*: the gate's seeds (A-B and lists), margin, the command, the scheduler."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from server.settings import TandemSettings


def test_defaults_and_overrides(monkeypatch: pytest.MonkeyPatch) -> None:
    defaults = TandemSettings().retrain
    assert defaults.scheduler and defaults.gate_margin == 0.0
    assert defaults.gate_seeds == list(range(23000, 23100))
    assert defaults.command == ["{python}", "-m", "server.cli", "retrain"]
    monkeypatch.setenv("TANDEM_RETRAIN__GATE_SEEDS", "23000-23002,23010")
    monkeypatch.setenv("TANDEM_RETRAIN__GATE_MARGIN", "0.05")
    monkeypatch.setenv("TANDEM_RETRAIN__COMMAND", '["{python}", "retrain.py"]')
    monkeypatch.setenv("TANDEM_RETRAIN__SCHEDULER", "false")
    retrain = TandemSettings().retrain
    assert retrain.gate_seeds == [23000, 23001, 23002, 23010]
    assert retrain.gate_margin == 0.05 and not retrain.scheduler
    assert retrain.command == ["{python}", "retrain.py"]


@pytest.mark.parametrize(("name", "value"), [("TANDEM_RETRAIN__GATE_SEEDS", "a-b"),
                                             ("TANDEM_RETRAIN__GATE_MARGIN", "1.5"),
                                             ("TANDEM_RETRAIN__POLL_S", "0")])
def test_bad_values_are_refused(monkeypatch: pytest.MonkeyPatch, name: str, value: str) -> None:
    monkeypatch.setenv(name, value)
    with pytest.raises(ValidationError):
        TandemSettings()
