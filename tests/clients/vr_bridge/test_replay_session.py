"""The replay bridge drives a real session: real server, real socket, real simulator."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import httpx
import pytest

from clients.session import SessionClient
from clients.session.credentials import auth_headers
from clients.vr_bridge.cli import main as vr_bridge_main
from clients.vr_bridge.recording import RecordingHeader, RecordingWriter, read_recording
from protocol import HandInput, Intent, IntentKind, Pose
from sim.teleop.synthetic_hand import synthetic_hand

RATE_HZ = 30
DURATION_S = 1.5
FORWARD_M = 0.12


def _write_forward_reach(path: Path) -> None:
    """A right hand moving 12 cm forward (-z in the y_up frame) with the clutch engaged."""
    keypoints = [[float(c) for c in point] for point in synthetic_hand(0.0)]
    with RecordingWriter(path, RecordingHeader(
            device={"kind": "vr_hand", "model": "synthetic", "rate_hz": RATE_HZ},
            source="test")) as writer:
        writer.write(Intent(seq=1, t=50.0, intent=IntentKind.CLUTCH_ENGAGE, source="motion"))
        steps = int(DURATION_S * RATE_HZ)
        for i in range(steps + 1):
            z = -0.3 - FORWARD_M * i / steps
            writer.write(HandInput(seq=i + 2, t=50.0 + i / RATE_HZ,
                                   wrist=Pose(p=[0.0, 1.0, z]), keypoints=keypoints))


async def _end_effector(url: str, session_id: str, token: str) -> list[float]:
    async with SessionClient(url, session_id, token) as client:
        state = await client.next_state(timeout=30)
        return list(state.ee_pose.p)


@pytest.mark.slow
def test_replayed_recording_moves_the_robot_at_its_timing(tandem_server: str,
                                                          tmp_path: Path) -> None:
    recording_path = tmp_path / "reach.jsonl"
    _write_forward_reach(recording_path)
    api = httpx.Client(base_url=f"{tandem_server}/api/v1", timeout=180.0, trust_env=False,
                       headers=auth_headers(None))
    created = api.post("/sessions", json={"task": "pick_place", "robot": "panda"}).json()
    session_id, token = created["id"], created["operator_token"]
    try:
        api.post(f"/sessions/{session_id}/start").raise_for_status()
        before = asyncio.run(_end_effector(tandem_server, session_id, token))
        started = time.monotonic()
        code = vr_bridge_main(["replay", str(recording_path), "--server", tandem_server,
                               "--session", session_id, "--token", token])
        elapsed = time.monotonic() - started
        assert code == 0
        after = asyncio.run(_end_effector(tandem_server, session_id, token))
    finally:
        api.post(f"/sessions/{session_id}/end")
    # Original timing: the replay cannot finish before the recording's own duration.
    assert elapsed >= 0.95 * read_recording(recording_path).duration_s
    # Hand forward (-z in y_up) is robot +x; the clutch intent in the file engaged the arm.
    assert after[0] - before[0] > 0.05, (before, after)
    assert abs(after[1] - before[1]) < 0.03 and abs(after[2] - before[2]) < 0.03
