import pytest

from clients.session.stats import ClientStats
from clients.sim_operator.episode import EpisodeResult
from clients.sim_operator.plans import PlanReport
from clients.sim_operator.summary import RunSummary


def _episode(outcome: str, wall: float, steps: int, attempts: int = 1) -> EpisodeResult:
    return EpisodeResult(episode=0, seed=1, outcome=outcome, reason="x", wall_s=wall, steps=steps,
                         plan_runs=1, plan=PlanReport(grasp_attempts=attempts))


def test_summary_counts_successes_and_times_only_successes() -> None:
    summary = RunSummary(server="http://h", session_id="s", task="pick_place", robot="panda",
                         mode="teleop", device="vr", skill="expert", codec="json",
                         episodes_requested=3, stats=ClientStats.empty())
    summary.episodes = [_episode("succeeded", 10.0, 200), _episode("failed", 30.0, 600, 3),
                        _episode("succeeded", 14.0, 280, 2)]
    data = summary.as_dict()
    assert summary.ok and data["success_rate"] == pytest.approx(2 / 3)
    assert data["time_to_success_s"]["mean"] == pytest.approx(12.0)
    assert data["episode_length_steps"]["median"] == pytest.approx(280.0)
    assert data["grasp_attempts"] == 6
    assert "success rate      67% (2)" in summary.text()


def test_a_run_error_or_missing_episode_is_not_ok() -> None:
    summary = RunSummary(server="http://h", session_id=None, task="stack", robot=None,
                         mode="teleop", device="controller", skill="novice", codec="binary",
                         episodes_requested=2)
    summary.episodes = [_episode("failed", 5.0, 100)]
    assert not summary.ok  # one of two episodes never ran
    summary.run_error = "ConnectionLost: gone"
    data = summary.as_dict()
    assert data["ok"] is False and data["success_rate"] == 0.0
    assert "RUN ERROR" in summary.text()
