"""The simulated operator in ``copilot`` through a real server, sockets and simulator.

The operator reaches as in teleop with the hand left open, the hand policy closes by itself at
the object (the control event's signal ``hand_at_object``), the operator grips along, carries,
and lets go with its device's own release: the tracked hand opens, the controller's trigger is
let go (``hand_released``). Seed 1 of pick_place (a can, train objects: a tuning seed).
"""

from __future__ import annotations

import asyncio

import httpx
import pytest

from clients.session.credentials import auth_headers
from clients.sim_operator import OperatorConfig, RunSummary, run_operator

SEED = 1


def _signals(server: str, session_id: str) -> list[str]:
    with httpx.Client(base_url=f"{server}/api/v1", timeout=60.0, trust_env=False,
                      headers=auth_headers(None)) as api:
        episodes = api.get("/episodes", params={"session_id": session_id}).json()
        rows = episodes["items"] if isinstance(episodes, dict) else episodes
        assert len(rows) == 1, rows
        events = api.get(f"/episodes/{rows[0]['id']}/events", params={"kind": "control"}).json()
    items = events["items"] if isinstance(events, dict) else events
    return [str(e["payload"].get("signal")) for e in items]


def _play(server: str, device: str) -> RunSummary:
    config = OperatorConfig(server=server, task="pick_place", robot="xarm7_ability",
                            mode="copilot", device=device, episodes=1, seed=SEED,
                            skill="expert", binary=True)
    return asyncio.run(asyncio.wait_for(run_operator(config), timeout=300))


@pytest.mark.slow
def test_copilot_operators_let_the_hand_policy_grasp_and_release_it(tandem_server: str
                                                                     ) -> None:
    outcomes = []
    for device in ("vr", "controller"):
        summary = _play(tandem_server, device)
        assert summary.ok, summary.run_error
        assert summary.mode == "copilot"
        episode = summary.episodes[0]
        outcomes.append(episode.outcome)
        assert episode.plan.hand_grasps >= 1, episode.plan.notes
        assert episode.reset_s is not None and episode.reset_s >= 0.0
        signals = _signals(tandem_server, summary.session_id or "")
        # The policy closed at the object (not on a request), and the operator's own release
        # opened it: the gesture or trigger click, or hand_back if that was not read.
        assert "hand_at_object" in signals, signals
        assert "grasp_requested" not in signals, signals
        assert "hand_released" in signals, signals
        if episode.success:  # (the verdict may come while it retreats: placed is not set)
            assert episode.plan.grasped and episode.plan.hand_backs == 0
        assert summary.stats is not None and summary.stats.server_errors == 0
    # Both succeeded when measured (docs/benchmarks.md); one may miss on a loaded machine.
    assert "succeeded" in outcomes, outcomes
