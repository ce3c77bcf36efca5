"""Observation + control status -> the protocol's `State` message (robot base frame)."""

from __future__ import annotations

import numpy as np

from protocol import ControlSource, HandStatus, Pose, State
from protocol.messages import ControlStatus, Timing
from server.worker.messages import OperatorSample
from sim.workcell import Observation


def pose_of(pose7: np.ndarray) -> Pose:
    """A (7,) xyz + wxyz array as a protocol `Pose`."""
    values = [float(v) for v in pose7]
    return Pose(p=values[:3], q=values[3:7])


def build_state(
    obs: Observation,
    *,
    episode: int | None,
    source: ControlSource,
    trigger: str,
    clutch: bool,
    loop_overruns: int,
    input_age_ms: float | None,
    latency_ms: float | None,
    applied: OperatorSample | None,
    switch_prob: float | None,
    hand: HandStatus | None = None,
) -> State:
    """The state after a step that applied `applied` (echoed, so the client can time its round
    trip). ``seq`` and ``t`` are placeholders: the server stamps them per connection."""
    message = applied.message if applied is not None else None
    state = State(
        seq=0, t=0.0, step=obs.step, episode=episode, sim_time=float(obs.sim_time),
        qpos=[float(v) for v in np.concatenate([obs.arm_q, obs.hand_q])],
        ee_pose=pose_of(obs.ee_pose),
        objects={name: pose_of(pose) for name, pose in obs.objects.items()},
        control=ControlStatus(source=source, trigger=trigger), clutch=clutch,
        timing=Timing(loop_overruns=loop_overruns, input_age_ms=input_age_ms,
                      latency_ms=latency_ms),
        echo_seq=message.seq if message is not None else None,
        echo_t=message.t if message is not None else None,
    )
    if switch_prob is not None:  # only a session with a switcher sends it
        state = state.model_copy(update={"switch_prob": switch_prob})
    if hand is not None:  # only a session whose hand a hand policy drives (copilot)
        state = state.model_copy(update={"hand": hand})
    return state
