"""A scripted assist-manual operator over a real socket: drive the palm towards the object with
the clutch held, press ``request_grasp`` once it is near, let the grasp policy run, end the
episode. It stands in for the simulated operator's own assist-manual behaviour in tests."""

from __future__ import annotations

import asyncio

import numpy as np

from protocol import State
from tests.server.operator_socket import OperatorSocket

NEAR_M = 0.15  # the palm this close to the object centre: hand over
STEP_M = 0.02  # tracking-frame motion per sample at most (a hand, not a teleport)
RATE_HZ = 30.0


async def drain_state(operator: OperatorSocket, timeout: float = 10.0) -> State:
    """The newest state message queued (skipping older ones), waiting for one if none."""
    state = await operator.state(timeout)
    while True:
        try:
            message = await operator.next_message(timeout=0.001)
        except TimeoutError:
            return state
        if message.type == "state":
            state = message


async def hand_over_episode(operator: OperatorSocket, *, approach_s: float = 12.0,
                            after_frames: int = 45, offset: tuple[float, float, float] = (
                                0.0, 0.0, 0.08)) -> dict:
    """One episode: approach, request_grasp when near, stream while the policy runs, end it.
    Returns where it handed over (palm-object distance) and how many samples it took."""
    rotation = np.asarray(operator.welcome.alignment.rotation, dtype=float).reshape(3, 3)
    scale = float(operator.welcome.alignment.scale)
    device = np.array([0.0, 1.0, 0.3])
    await operator.controller(device.tolist(), grip=1.0)
    samples, distance, requested = 0, float("inf"), False
    deadline = asyncio.get_running_loop().time() + approach_s
    while asyncio.get_running_loop().time() < deadline:
        state = await drain_state(operator)
        ee = np.asarray(state.ee_pose.p, dtype=float)
        target_object = next(iter(state.objects.values()))
        obj = np.asarray(target_object.p, dtype=float)
        distance = float(np.linalg.norm(ee - obj))
        if distance < NEAR_M:
            await operator.intent("request_grasp")
            requested = True
            break
        delta_base = (obj + np.asarray(offset)) - ee
        delta = rotation.T @ delta_base / scale
        norm = float(np.linalg.norm(delta))
        device = device + (delta if norm < STEP_M else delta * STEP_M / norm)
        await operator.controller(device.tolist(), grip=1.0)
        samples += 1
        await asyncio.sleep(1.0 / RATE_HZ)
    for _ in range(after_frames):
        await operator.controller(device.tolist(), grip=1.0)
        await asyncio.sleep(1.0 / RATE_HZ)
    await operator.intent("end_episode")
    return {"requested": requested, "distance": distance, "samples": samples}
