"""`tandem eval grasp` end to end: the shipped checkpoint on the held-out objects, in the real
simulator, with the closed-loop retry counted apart from first attempts."""

from __future__ import annotations

import json

import pytest

from server.cli import main as tandem


@pytest.mark.slow
def test_eval_grasp_reports_first_attempts_and_retries_apart(capsys: pytest.CaptureFixture[str]) -> None:
    code = tandem(["eval", "grasp", "--methods", "cvae", "--modes", "autonomous", "--trials", "1",
                   "--retries", "1", "--json"])
    assert code == 0
    (result,) = json.loads(capsys.readouterr().out)["results"]
    assert result["method"] == "cvae" and result["mode"] == "autonomous"
    assert result["trials"] == len(result["per_object"]) == 7  # one per held-out object
    assert result["retries"] == 1
    # A retry can only add lifts to the first attempts, never replace them.
    assert result["successes"] <= result["successes_with_retry"] <= result["trials"]
    assert result["success_rate_with_retry"] >= result["success_rate"]


def test_eval_grasp_rejects_an_unknown_method(capsys: pytest.CaptureFixture[str]) -> None:
    assert tandem(["eval", "grasp", "--methods", "oracle", "--trials", "1"]) != 0
    assert "oracle" in capsys.readouterr().err


def test_eval_grasp_rejects_a_negative_retry_count(capsys: pytest.CaptureFixture[str]) -> None:
    assert tandem(["eval", "grasp", "--retries", "-1", "--trials", "1"]) != 0
    assert "retries must be >= 0" in capsys.readouterr().err
