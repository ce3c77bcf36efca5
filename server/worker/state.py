"""Observation + control status -> the protocol's `State` message (robot base frame)."""

from __future__ import annotations

import numpy as np

from protocol import ControlSource, Pose, State
from protocol.messages import ControlStatus, Timing


def pose_of(pose7: np.ndarray) -> Pose:
    """A (7,) xyz + wxyz array as a protocol `Pose`."""
    values = [float(v) for v in pose7]
    return Pose(p=values[:3], q=values[3:7])


def build_state(
    *,
    step: int,
    episode: int | None,
    sim_time: float,
    qpos: np.ndarray,
    ee_pose: np.ndarray,
    objects: dict[str, np.ndarray],
    source: ControlSource,
    trigger: str,
    clutch: bool,
    loop_overruns: int,
    input_age_ms: float | None,
    latency_ms: float | None,
    echo_seq: int | None,
    echo_t: float | None,
) -> State:
    """``seq`` and ``t`` are placeholders: the server stamps them per connection."""
    return State(
        seq=0, t=0.0, step=step, episode=episode, sim_time=float(sim_time),
        qpos=[float(v) for v in qpos], ee_pose=pose_of(ee_pose),
        objects={name: pose_of(pose) for name, pose in objects.items()},
        control=ControlStatus(source=source, trigger=trigger), clutch=clutch,
        timing=Timing(loop_overruns=loop_overruns, input_age_ms=input_age_ms,
                      latency_ms=latency_ms),
        echo_seq=echo_seq, echo_t=echo_t,
    )
