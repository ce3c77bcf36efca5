"""The controller bridge drives a real session (keys from a script instead of a terminal), and
calibrations round-trip through the server's REST API."""

from __future__ import annotations

import asyncio

import httpx
import numpy as np
import pytest

from clients.controller_bridge.calibration import CalibrationStore, DeviceKey, PoseCalibration
from clients.controller_bridge.keyboard import KeyboardDevice
from clients.controller_bridge.runtime import BridgeOptions, run_controller_bridge
from clients.session import SessionClient
from clients.session.credentials import auth_headers
from protocol.rotations import axis_angle_to_matrix as rotation_about


class ScriptedKeys:
    """A key source that 'holds' keys for a number of polls (what auto-repeat would send)."""

    def __init__(self, script: list[tuple[list[str], int]]) -> None:
        self.polls = [keys for keys, count in script for _ in range(count)]

    def open(self) -> None:
        pass

    def read_keys(self) -> list[str]:
        return self.polls.pop(0) if self.polls else []

    def close(self) -> None:
        pass


async def _drive(url: str, session_id: str, token: str) -> tuple[list[float], list[float], dict]:
    async with SessionClient(url, session_id, token) as client:
        before = list((await client.next_state(timeout=30)).ee_pose.p)
        # 1 cm per key press, one press per tick: 30 presses = 30 cm asked, then hands off.
        device = KeyboardDevice(keys=ScriptedKeys([(["w"], 30), ([], 15)]))
        stats = await run_controller_bridge(client, device,
                                            options=BridgeOptions(max_duration_s=2.0))
        await asyncio.sleep(0.3)
        after = list((await client.next_state(timeout=5)).ee_pose.p)
        events = [e for e in client.pop_events() if e.kind == "device"]
        return before, after, {"stats": stats, "device": events[-1].data if events else None}


@pytest.fixture
def panda_session(tandem_server: str):
    api = httpx.Client(base_url=f"{tandem_server}/api/v1", timeout=180.0, trust_env=False,
                       headers=auth_headers(None))
    created = api.post("/sessions", json={"task": "pick_place", "robot": "panda"}).json()
    api.post(f"/sessions/{created['id']}/start").raise_for_status()
    yield created["id"], created["operator_token"]
    api.post(f"/sessions/{created['id']}/end")


@pytest.mark.slow
def test_keyboard_steps_move_the_end_effector_forward(tandem_server: str,
                                                      panda_session: tuple[str, str]) -> None:
    before, after, info = asyncio.run(_drive(tandem_server, *panda_session))
    assert info["device"]["kind"] == "keyboard" and info["device"]["frame"] == "z_up"
    assert info["stats"].samples_sent > 30
    assert after[0] - before[0] > 0.05, (before, after)  # "w" is +x of the robot base
    assert abs(after[1] - before[1]) < 0.03


def test_calibration_is_saved_and_reused_through_the_server(tandem_server: str) -> None:
    key = DeviceKey("grace", "spacemouse", "3Dconnexion SpaceMouse Compact")
    calibration = PoseCalibration(rotation=rotation_about([0, 0, 1], 0.3), scale=1.7,
                                  offsets={"bias": [3, -2, 1, 0, 0, 0]})

    async def round_trip() -> tuple[PoseCalibration | None, PoseCalibration | None]:
        async with CalibrationStore(tandem_server) as store:
            missing = await store.load(DeviceKey("grace", "gamepad", "none"))
            await store.save(key, calibration)
        async with CalibrationStore(tandem_server) as store:  # "next time"
            return missing, await store.load(key)

    missing, loaded = asyncio.run(round_trip())
    assert missing is None and loaded is not None
    np.testing.assert_allclose(loaded.rotation, calibration.rotation, atol=1e-12)
    assert loaded.scale == 1.7 and loaded.offsets == {"bias": [3, -2, 1, 0, 0, 0]}
    bad = httpx.put(f"{tandem_server}/api/v1/calibrations", trust_env=False,
                    headers=auth_headers(None), json={
        "operator": "grace", "device_kind": "gamepad", "rotation": [1.0] * 9, "scale": 1.0})
    assert bad.status_code == 422 and "orthonormal" in bad.text
