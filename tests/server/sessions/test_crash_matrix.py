"""The crash matrix: SIGKILL of the server, of a worker, or of both, at several moments of a
session; then (after a restart where the server died) the index must equal the recording, step
for step: step count, control segments (overall, arm and hand sources, trigger, steps),
``steps_by_source``, ``steps_by_part`` and the outcome word.

Moments: mid-way through a stream of operator steps, right at an episode's start, during a reset
(the previous episode's file still closing, the next one opening), and while the grasp policy
drives after a hand-over. Runs on SQLite and on PostgreSQL. Each test prints one ``crash:`` line
with the steps the operator had seen and the steps the file kept (the figure docs/benchmarks.md
quotes: ``pytest -s -k crash_matrix``).

The servers are shared per backend: a test that kills the server restarts it, and that
restarted server (which has just recovered the crash) serves the next test.
"""

from __future__ import annotations

import asyncio
import os
import signal
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from server.launcher import ServerProcess
from storage.recording.provenance import read_provenance
from tests.fixtures.postgres import PostgresServer, postgres_server  # noqa: F401  (fixture)
from tests.server.conftest import TEST_SERVER_ENV
from tests.server.live_server import api_client, create_session
from tests.server.operator_socket import OperatorSocket
from tests.server.policies.handover_operator import NEAR_M, STEP_M, drain_state

pytestmark = pytest.mark.slow

# The task's own failure words (sim/tasks/base.py: a dynamic actor fell or left the reach).
TASK_FAILURES = {"object_fell_off_table", "object_out_of_reach"}

MOMENTS = ["mid_steps", "episode_start", "reset", "takeover"]
CASES = ([("server", m) for m in MOMENTS] + [("worker", m) for m in MOMENTS]
         + [("both", "mid_steps")])


@dataclass
class Rig:
    """One backend's server, restarted after each test that kills it."""

    server: ServerProcess

    def ensure_running(self) -> None:
        if self.server.process is None or self.server.process.poll() is not None:
            self.server.start()

    def api(self) -> httpx.Client:
        return api_client(self.server, timeout=120)


@pytest.fixture(scope="module", params=["sqlite", "postgresql"])
def rig(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
        ) -> Iterator[Rig]:
    env = dict(TEST_SERVER_ENV)
    database_url = None
    if request.param == "postgresql":
        postgres: PostgresServer = request.getfixturevalue("postgres_server")
        database_url = postgres.create_database()
        env["TANDEM_DATABASE_URL"] = database_url
    rig = Rig(ServerProcess(tmp_path_factory.mktemp(f"crash-{request.param}"), env))
    try:
        yield rig
    finally:
        rig.server.stop()
        if database_url is not None:
            request.getfixturevalue("postgres_server").drop_database(database_url)


def _gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split(") ", 1)[1].startswith("Z")  # a zombie has exited
    except FileNotFoundError:
        return True


def _wait(probe: Any, timeout: float, what: str) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if result := probe():
            return result
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


@dataclass
class Seen:
    episode: int  # the episode in progress when the kill came
    step: int  # the last step of it the operator was shown


async def _stream(operator: OperatorSocket, until: Any, device: np.ndarray,
                  timeout: float = 20.0) -> Any:
    """Stream clutch-held samples at ~30 Hz until a state satisfies ``until``."""
    deadline = time.monotonic() + timeout
    state = None
    while time.monotonic() < deadline:
        await operator.controller(device.tolist(), grip=1.0)
        state = await drain_state(operator)
        if until(state):
            return state
        await asyncio.sleep(1 / 30)
    raise AssertionError(f"the session never reached the moment to crash at (last: step "
                         f"{state.step}, {state.control.source})")


async def _drive_to_moment(operator: OperatorSocket, moment: str, kill: Any) -> Seen:
    device = np.array([0.0, 1.0, 0.3])
    if moment == "mid_steps":
        state = await _stream(operator, lambda s: s.step >= 40 and s.control.source == "human",
                              device)
        kill()
        return Seen(state.episode, state.step)
    if moment in ("episode_start", "reset"):
        state = await _stream(operator, lambda s: s.step >= 20, device)
        await operator.intent("reset")
        if moment == "reset":  # the worker is inside env.reset() and closing the last file
            await asyncio.sleep(0.02)
            kill()
            return Seen(state.episode, state.step)
        started = await operator.wait_for(lambda m: m.type == "event"
                                          and m.kind == "episode_start")
        kill()
        return Seen(started.episode, 0)
    assert moment == "takeover"
    rotation = np.asarray(operator.welcome.alignment.rotation, dtype=float).reshape(3, 3)
    scale = float(operator.welcome.alignment.scale)
    for _ in range(600):  # approach the object the way tests/server/policies' operator does
        state = await drain_state(operator)
        ee = np.asarray(state.ee_pose.p, dtype=float)
        obj = np.asarray(next(iter(state.objects.values())).p, dtype=float)
        if float(np.linalg.norm(ee - obj)) < NEAR_M:
            break
        delta = rotation.T @ ((obj + np.array([0.0, 0.0, 0.08])) - ee) / scale
        norm = float(np.linalg.norm(delta))
        device = device + (delta if norm < STEP_M else delta * STEP_M / norm)
        await operator.controller(device.tolist(), grip=1.0)
        await asyncio.sleep(1 / 30)
    await operator.intent("request_grasp")
    grasping = await _stream(operator, lambda s: s.control.source == "policy:grasp", device)
    # A few steps into the policy's grasp (it may fail and hand back early: kill at once then).
    state = await _stream(operator, lambda s: s.step >= grasping.step + 5
                          or s.control.source != "policy:grasp", device)
    kill()
    return Seen(state.episode, state.step)


def _episode_rows(api: httpx.Client, session_id: str) -> list[dict[str, Any]]:
    page = api.get("/api/v1/episodes", params={"session_id": session_id, "sort": "started_at",
                                               "limit": 100}).json()
    return [api.get(f"/api/v1/episodes/{row['id']}").json() for row in page["items"]]


def _compare(rig: Rig, session_id: str) -> list[str]:
    """Every disagreement between the index and the recordings of the session."""
    problems: list[str] = []
    recordings = rig.server.data_dir / "recordings" / session_id
    with rig.api() as api:
        rows = _episode_rows(api, session_id)
    files = sorted(recordings.glob("*.mcap"))
    indexed = {Path(row["recording_key"]).name for row in rows}
    if {f.name for f in files} != indexed:
        problems.append(f"files {[f.name for f in files]} vs index {sorted(indexed)}")
    if list(recordings.glob("*.partial")):
        problems.append(f"unrecovered: {list(recordings.glob('*.partial'))}")
    for row in rows:
        path = recordings / Path(row["recording_key"]).name
        if not path.exists():
            continue
        recorded = read_provenance(path)
        name = path.name
        if row["status"] != (recorded.outcome or "interrupted"):
            problems.append(f"{name}: index {row['status']}, file {recorded.outcome}")
        if row["steps"] != recorded.steps:
            problems.append(f"{name}: index {row['steps']} steps, file {recorded.steps}")
        segments = [(s["source"], s["arm_source"], s["hand_source"], s["trigger"],
                     s["start_step"], s["end_step"]) for s in row["control_segments"]]
        runs = [(r.source, r.arm_source, r.hand_source, r.trigger, r.start_step, r.end_step)
                for r in recorded.runs]
        if segments != runs:
            problems.append(f"{name}: segments {segments} vs file {runs}")
        if row["steps_by_source"] != recorded.steps_by_source():
            problems.append(f"{name}: {row['steps_by_source']} vs {recorded.steps_by_source()}")
        if row["steps_by_part"] != recorded.steps_by_part():
            problems.append(f"{name}: {row['steps_by_part']} vs {recorded.steps_by_part()}")
        for s in row["control_segments"]:
            if s["end_step"] == s["start_step"] or s["start_sim_time"] is None:
                problems.append(f"{name}: empty or untimed segment {s}")
    return problems


@pytest.mark.parametrize(("victim", "moment"), CASES, ids=[f"{v}-{m}" for v, m in CASES])
def test_index_equals_recording_after_a_kill(rig: Rig, victim: str, moment: str) -> None:
    rig.ensure_running()
    mode = "assist-manual" if moment == "takeover" else "teleop"
    created = create_session(rig.server, mode=mode, operator="crash-test")
    session_id = created["id"]
    with rig.api() as api:
        worker_pid = api.get(f"/api/v1/sessions/{session_id}").json()["worker"]["pid"]
    server_process = rig.server.process
    assert server_process is not None

    def kill() -> None:
        if victim in ("worker", "both"):
            os.kill(worker_pid, signal.SIGKILL)
        if victim in ("server", "both"):
            os.kill(server_process.pid, signal.SIGKILL)

    async def scenario() -> Seen:
        operator = await OperatorSocket.join(rig.server.ws_url, session_id,
                                             created["operator_token"])
        seen = await _drive_to_moment(operator, moment, kill)
        await operator.closed(timeout=30)
        return seen

    seen = asyncio.run(scenario())
    if victim == "worker":
        with rig.api() as api:
            _wait(lambda: api.get(f"/api/v1/sessions/{session_id}").json()["status"] == "failed",
                  30, "the session to fail")
    else:
        server_process.wait(30)
        # The orphaned worker notices its server is gone and closes its recording.
        _wait(lambda: _gone(worker_pid), 30, "the orphaned worker to exit")
        rig.server.start()  # recovers the crash before it answers /healthz
    # The index catches up through one writer thread: give it a moment, then demand equality.
    try:
        _wait(lambda: not _compare(rig, session_id), 20, "the index to match")
    except AssertionError:
        pass
    problems = _compare(rig, session_id)
    assert problems == [], "\n".join(problems)

    with rig.api() as api:
        rows = _episode_rows(api, session_id)
        detail = api.get(f"/api/v1/sessions/{session_id}").json()
    crashed = next(r for r in rows if r["index"] == seen.episode)
    # While the grasp policy drives, the task itself can end the episode (a knocked object rolls
    # out of reach) in the ~50 ms between the last state the operator saw and the kill. That
    # episode was not cut short: file and index agree on the task's verdict (checked above),
    # and only a later episode, if the worker had begun one, is interrupted.
    ended_by_task = (moment == "takeover" and crashed["status"] == "failed"
                     and crashed["failure_reason"] in TASK_FAILURES)
    if ended_by_task:
        print(f"\ncrash: {victim} takeover: the task ended episode {crashed['index']} "
              f"({crashed['failure_reason']}) before the kill landed")
        assert crashed["steps_by_source"].get("policy:grasp", 0) > 0, crashed
        assert all(r["status"] == "interrupted" for r in rows if r["index"] > crashed["index"])
        return
    # The episode in progress when the kill came is the session's last; a crash cut it short.
    assert rows[-1]["status"] == "interrupted", rows[-1]
    if moment == "reset" and crashed is not rows[-1]:
        # The kill came after the worker had ended the shown episode for the reset (its file
        # closed as aborted) and begun the next one: both are what the files say.
        assert (crashed["status"], crashed["failure_reason"]) == ("aborted", "reset"), crashed
    else:
        assert crashed["status"] == "interrupted", crashed
    assert detail["status"] in ("failed", "interrupted")
    if moment == "takeover":  # the kill came while the policy drove, and the file says so
        assert crashed["steps_by_source"].get("policy:grasp", 0) > 0, crashed
    lost = max(0, seen.step - crashed["steps"])
    period_ms = 1000.0 / detail["control_hz"]
    print(f"\ncrash: {victim:6s} {moment:13s} operator saw step {seen.step:4d}, file and index "
          f"hold {crashed['steps']:4d} steps, lost {lost} ({lost * period_ms:.0f} ms)")
    # Bounded loss: the recorder flushes small chunks, so a crash costs well under a second.
    assert lost <= 10, f"{lost} steps lost"
