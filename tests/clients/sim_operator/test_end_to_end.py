"""Simulated operators complete pick-and-place through a real server, sockets and simulator.

Pure teleoperation (mode ``teleop``): the operator's stream is the only thing moving the robot,
once with VR hand messages (wrist pose + 21 keypoints, clutch by intents) and once with
controller messages (pose, trigger, grip as clutch) through the ``tandem operator`` CLI.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
import time

import httpx
import pytest

from clients.session.credentials import auth_headers
from clients.sim_operator import OperatorConfig, run_operator
from tests.clients.conftest import REPO, free_port

# The panda's parallel gripper holds the task objects reliably; the Ability hand's side power
# grasp lifted this can in about 5 of 6 runs when measured, too often failing for a test that
# must not flake, so the end-to-end runs use the panda. Both robots run the same operator code.
ROBOT = "panda"
SEED = 1  # pick_place seed 1: a can


def _check_success(summary: dict) -> None:
    assert summary["ok"], summary["run_error"]
    assert summary["episodes_run"] == 1
    episode = summary["episodes"][0]
    assert episode["outcome"] == "succeeded", episode
    assert episode["reason"] == "task_success"
    assert episode["steps"] > 20  # it took real control steps, not a shortcut
    assert summary["latency"]["input_to_state_rtt"]["count"] > 10
    assert summary["messages"]["server_errors"] == 0


@pytest.mark.slow
def test_vr_operator_completes_pick_and_place(tandem_server: str) -> None:
    config = OperatorConfig(server=tandem_server, task="pick_place", robot=ROBOT, device="vr",
                            episodes=1, seed=SEED, skill="expert", binary=True)
    summary = asyncio.run(asyncio.wait_for(run_operator(config), timeout=240))
    _check_success(summary.as_dict())
    assert summary.stats is not None and summary.stats.binary_frames > 0
    # The session it created was ended afterwards.
    detail = httpx.get(f"{tandem_server}/api/v1/sessions/{summary.session_id}",
                       trust_env=False, headers=auth_headers(None)).json()
    assert detail["status"] == "ended"
    assert detail["episodes"][0]["status"] == "succeeded"


@pytest.mark.slow
def test_controller_operator_cli_joins_a_session_and_completes_it(tandem_server: str) -> None:
    api = httpx.Client(base_url=f"{tandem_server}/api/v1", timeout=120.0, trust_env=False,
                       headers=auth_headers(None))
    created = api.post("/sessions", json={"task": "pick_place", "robot": ROBOT, "seed": SEED})
    assert created.status_code == 201, created.text
    session = created.json()
    try:
        result = subprocess.run(
            [sys.executable, "-m", "server.cli", "operator", "--sim", "--server", tandem_server,
             "--session", session["id"], "--token", session["operator_token"],
             "--device", "controller", "--task", "pick_place", "--episodes", "1",
             "--seed", str(SEED), "--json", "--auth", "hello"],
            cwd=REPO, env=os.environ.copy(), capture_output=True, text=True, timeout=300,
            check=False,
        )
        assert result.returncode == 0, result.stderr
        summary = json.loads(result.stdout)
        _check_success(summary)
        assert "episode 1/1: succeeded" in result.stderr  # progress on stderr
        # A joined session is left running for whoever owns it.
        assert api.get(f"/sessions/{session['id']}").json()["status"] == "running"
    finally:
        api.post(f"/sessions/{session['id']}/end")
        api.close()


def test_cli_exits_non_zero_when_episodes_cannot_run() -> None:
    dead = f"http://127.0.0.1:{free_port()}"  # nothing listens there
    result = subprocess.run(
        [sys.executable, "-m", "server.cli", "operator", "--sim", "--server", dead, "--json"],
        cwd=REPO, capture_output=True, text=True, timeout=60, check=False,
    )
    assert result.returncode == 1
    summary = json.loads(result.stdout)
    assert summary["ok"] is False and "RestError" in summary["run_error"]
    assert summary["episodes_run"] == 0


def test_cli_rejects_bad_arguments() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "server.cli", "operator", "--sim", "--session", "abc"],
        cwd=REPO, capture_output=True, text=True, timeout=60, check=False,
    )
    assert result.returncode == 2
    assert "token" in result.stderr


@pytest.mark.slow
def test_cli_exits_non_zero_when_the_session_worker_dies(tandem_server: str) -> None:
    api = httpx.Client(base_url=f"{tandem_server}/api/v1", timeout=120.0, trust_env=False,
                       headers=auth_headers(None))
    created = api.post("/sessions", json={"task": "pick_place", "robot": ROBOT, "seed": SEED})
    session = created.json()
    try:
        operator = subprocess.Popen(
            [sys.executable, "-m", "server.cli", "operator", "--sim", "--server", tandem_server,
             "--session", session["id"], "--token", session["operator_token"],
             "--device", "controller", "--episodes", "3", "--json"],
            cwd=REPO, env=os.environ.copy(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 120
        while True:  # wait until the operator is driving an episode
            detail = api.get(f"/sessions/{session['id']}").json()
            if detail["status"] == "running" and detail["operator_connected"]:
                break
            assert time.monotonic() < deadline and operator.poll() is None
            time.sleep(0.2)
        time.sleep(1.0)
        os.kill(detail["worker"]["pid"], signal.SIGKILL)
        stdout, stderr = operator.communicate(timeout=120)
        assert operator.returncode == 1, stderr
        summary = json.loads(stdout)
        assert summary["ok"] is False and summary["episodes_run"] == 0
        assert "session_failed" in summary["run_error"]  # the server's own words, passed on
    finally:
        api.post(f"/sessions/{session['id']}/end")
        api.close()
