"""Simulated operators approaching objects, with a labelled switch frame — for development and
tests only. Real switcher training data are `assist-manual` episodes read back from storage
(`policies.switcher.recorded`); this generator stands in until those exist, and lets tests run
without a server.

A simulated operator (driving the real arm through `ArmIK` in a real `Workcell`):

1. reaches (minimum-jerk) from the rest pose to a hover point above the object, off-centre and
   with the hand yawed away from its final heading;
2. may pause there — hovering near the object is exactly what must NOT trigger the switch;
3. descends to a good pre-grasp: palm down, `pregrasp_height` above the object's top, hand
   centred over it, fingers pointing away from the robot;
4. pre-shapes the hand (thumb into opposition, fingers slightly curled) in a window that may end
   before or after the arm arrives;
5. "presses grasp" a human reaction time after the robot first *is* at the pre-grasp with the
   hand pre-shaped — that frame is the label;
6. keeps teleoperating for `frames_after` frames (creeping down, starting to close), so that
   frames after the switch exist to learn the falling side of the soft label from.

The switch depends on where the palm is relative to the object's *top* (the object's size, not
just its centre) and on the fingers (pre-shape), which is what the Table III ablations probe.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from policies.errors import DatasetError
from policies.geometry import pose7_to_matrix, rotation_angle
from policies.switcher.dataset import SwitcherEpisode

if TYPE_CHECKING:
    from sim.workcell import Workcell

Progress = Callable[[str], None]
_PALM_DOWN = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # fingers along +x
_ALONG_FINGERS = 0.08  # m from the palm origin to the point the operator centres over the object


@dataclass(frozen=True)
class SimulatedOperator:
    """Ranges the simulated operators' motions are drawn from (seconds, metres, radians)."""

    reach_time: tuple[float, float] = (1.0, 1.8)
    hover_height: tuple[float, float] = (0.09, 0.16)  # above the object's top
    hover_offset: tuple[float, float] = (0.02, 0.07)  # horizontal, random direction
    hover_yaw: tuple[float, float] = (np.radians(20), np.radians(50))  # off the final heading
    hover_pause: tuple[float, float] = (0.0, 1.2)
    descend_time: tuple[float, float] = (0.8, 1.5)
    pregrasp_height: tuple[float, float] = (0.05, 0.07)  # palm above the object's top
    final_yaw: float = np.radians(25)  # final heading within this of +x
    preshape_time: tuple[float, float] = (0.4, 0.8)
    preshape_start: tuple[float, float] = (-0.6, 0.5)  # s relative to the end of the descent
    preshape: tuple[float, ...] = (-0.5, 0.3, 0.3, 0.3, 0.3, 0.2)  # Ability action order
    reaction_frames: tuple[int, int] = (2, 5)
    position_tolerance: float = 0.012  # "at the pre-grasp": palm within this...
    rotation_tolerance: float = np.radians(8)  # ...and this...
    preshape_tolerance: float = 0.12  # ...and every hand joint within this of the pre-shape
    frames_after: int = 30
    tremor: float = 0.001  # m of hand tremor per frame
    n_points: int = 256


def _minimum_jerk(s: float) -> float:
    s = min(1.0, max(0.0, s))
    return s**3 * (10 - 15 * s + 6 * s**2)


def _pose(position: np.ndarray, yaw: float) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = Rotation.from_rotvec([0.0, 0.0, yaw]).as_matrix() @ _PALM_DOWN
    out[:3, 3] = position - out[:3, 2] * _ALONG_FINGERS
    return out


def _blend(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    from scipy.spatial.transform import Slerp

    out = np.eye(4)
    out[:3, 3] = (1 - s) * a[:3, 3] + s * b[:3, 3]
    slerp = Slerp([0, 1], Rotation.from_matrix(np.stack([a[:3, :3], b[:3, :3]])))
    out[:3, :3] = slerp([s]).as_matrix()[0]
    return out


def simulate_approach(
    workcell: Workcell,
    seed: int,
    object_id: str | None = None,
    operator: SimulatedOperator = SimulatedOperator(),
    episode_id: str | None = None,
) -> SwitcherEpisode | None:
    """One simulated approach in `workcell`, or None if the operator never reached a
    pre-grasp (an unreachable placement)."""
    from sim.teleop.ik import ArmIK

    rng = np.random.default_rng(seed)
    options = {"object_id": object_id} if object_id else {}
    obs = workcell.reset(seed=seed, options=options)
    spec = workcell.spec
    ik = ArmIK(spec)
    dt = spec.control_dt
    cloud = workcell.object_points(operator.n_points, rng=rng)
    centre, top = cloud.mean(axis=0), float(cloud[:, 2].max())
    final_yaw = rng.uniform(-operator.final_yaw, operator.final_yaw)
    pregrasp_point = np.array([centre[0], centre[1], top + rng.uniform(*operator.pregrasp_height)])
    pregrasp = _pose(pregrasp_point, final_yaw)
    direction = rng.uniform(-np.pi, np.pi)
    hover_point = pregrasp_point + np.array(
        [*(rng.uniform(*operator.hover_offset) * np.array([np.cos(direction), np.sin(direction)])),
         rng.uniform(*operator.hover_height) - (pregrasp_point[2] - top)]
    )
    hover = _pose(hover_point, final_yaw + rng.choice([-1, 1]) * rng.uniform(*operator.hover_yaw))
    start = pose7_to_matrix(obs.ee_pose)
    t_reach = rng.uniform(*operator.reach_time)
    t_pause = rng.uniform(*operator.hover_pause)
    t_descend = rng.uniform(*operator.descend_time)
    t_arrive = t_reach + t_pause + t_descend
    t_shape0 = max(0.0, t_arrive + rng.uniform(*operator.preshape_start))
    t_shape1 = t_shape0 + rng.uniform(*operator.preshape_time)
    preshape = np.asarray(operator.preshape) + rng.normal(0, 0.05, len(operator.preshape))
    preshape = np.clip(preshape, spec.hand_lower, spec.hand_upper)
    open_hand = np.asarray(spec.rest_hand_q, dtype=np.float64)
    reaction = int(rng.integers(operator.reaction_frames[0], operator.reaction_frames[1] + 1))
    max_frames = int(np.ceil((max(t_arrive, t_shape1) + 2.0) / dt))

    arm_cmd = obs.arm_q.copy()
    points, joints, poses = [], [], []
    ready_at: int | None = None
    switch: int | None = None
    frame = 0
    while True:
        t = frame * dt
        if switch is not None:
            # Past the press: the operator keeps creeping down and starts to close the hand.
            s = (frame - switch) / operator.frames_after
            target = pregrasp.copy()
            target[2, 3] -= 0.02 * s
            hand = preshape + 0.4 * s * (np.asarray(spec.hand_upper) > 0) * (preshape >= 0)
        elif t < t_reach:
            target = _blend(start, hover, _minimum_jerk(t / t_reach))
        elif t < t_reach + t_pause:
            target = hover
        else:
            target = _blend(hover, pregrasp, _minimum_jerk((t - t_reach - t_pause) / t_descend))
        if switch is None:
            shaping = _minimum_jerk((t - t_shape0) / (t_shape1 - t_shape0))
            hand = open_hand + shaping * (preshape - open_hand)
        target = target.copy()
        target[:3, 3] += rng.normal(0.0, operator.tremor, 3)
        arm_cmd = ik.step(arm_cmd, target, dt)
        hand_cmd = np.clip(hand, spec.hand_lower, spec.hand_upper)
        obs = workcell.step(np.concatenate([arm_cmd, hand_cmd]))
        points.append(workcell.object_points(operator.n_points, rng=rng))
        joints.append(np.concatenate([obs.arm_q, obs.hand_q]))
        poses.append(obs.ee_pose.copy())
        if ready_at is None:
            palm = pose7_to_matrix(obs.ee_pose)
            at_pose = (
                np.linalg.norm(palm[:3, 3] - pregrasp[:3, 3]) < operator.position_tolerance
                and rotation_angle(palm[:3, :3], pregrasp[:3, :3]) < operator.rotation_tolerance
            )
            shaped = np.max(np.abs(obs.hand_q - preshape)) < operator.preshape_tolerance
            if at_pose and shaped:
                ready_at = frame
        if switch is None and ready_at is not None and frame >= ready_at + reaction:
            switch = frame
        frame += 1
        if switch is not None and frame > switch + operator.frames_after:
            break
        if switch is None and frame >= max_frames:
            return None
    return SwitcherEpisode(
        episode_id=episode_id or f"sim-approach-{seed}",
        points=np.stack(points).astype(np.float32),
        joint_q=np.stack(joints),
        ee_pose=np.stack(poses),
        switch_frame=switch,
        control_dt=dt,
        object_id=workcell.observe().target_object,
        source="sim-generator",
    )


def approach_episode_id(seed: int, attempt: int) -> str:
    """Id of the `attempt`-th simulated approach of generator seed `seed`."""
    return f"sim-approach-s{seed}-a{attempt}"


def parse_approach_episode_id(episode_id: str) -> tuple[int, int]:
    """(seed, attempt) of an id made by `approach_episode_id`."""
    try:
        seed, attempt = episode_id.removeprefix("sim-approach-s").split("-a")
        return int(seed), int(attempt)
    except ValueError:
        raise DatasetError(f"{episode_id!r} is not a simulated approach id") from None


def simulate_attempt(
    workcell: Workcell, seed: int, attempt: int, operator: SimulatedOperator = SimulatedOperator(),
    object_ids: Sequence[str] | None = None,
) -> SwitcherEpisode | None:
    """Attempt `attempt` of generator seed `seed`: seeded on its own, so any attempt can be
    simulated again without the ones before it."""
    object_id = object_ids[attempt % len(object_ids)] if object_ids else None
    return simulate_approach(
        workcell, seed * 100_003 + attempt, object_id, operator,
        episode_id=approach_episode_id(seed, attempt),
    )


def simulated_approach_episodes(
    workcell: Workcell,
    n_episodes: int,
    seed: int = 0,
    object_ids: Sequence[str] | None = None,
    operator: SimulatedOperator = SimulatedOperator(),
    progress: Progress | None = None,
) -> list[SwitcherEpisode]:
    """`n_episodes` labelled simulated approaches: attempts 0, 1, ... of generator `seed`, the
    ones where the operator never reached a pre-grasp left out (objects drawn by the task from
    its split unless `object_ids` is given, cycled)."""
    started = time.perf_counter()
    episodes: list[SwitcherEpisode] = []
    attempt = failures = 0
    while len(episodes) < n_episodes:
        if failures > n_episodes + 10:
            raise DatasetError(f"only {len(episodes)} of {n_episodes} simulated approaches "
                               "reached a pre-grasp")
        episode = simulate_attempt(workcell, seed, attempt, operator, object_ids)
        attempt += 1
        if episode is None:
            failures += 1
            continue
        episodes.append(episode)
        if progress is not None and (len(episodes) % 10 == 0 or len(episodes) == n_episodes):
            progress(
                f"[switcher-data] {len(episodes)}/{n_episodes} episodes "
                f"({time.perf_counter() - started:.0f} s)"
            )
    return episodes


def approach_episodes_by_id(
    workcell: Workcell,
    episode_ids: Sequence[str],
    operator: SimulatedOperator = SimulatedOperator(),
    object_ids: Sequence[str] | None = None,
) -> list[SwitcherEpisode]:
    """The simulated approaches with these ids, simulated again."""
    episodes = []
    for episode_id in episode_ids:
        seed, attempt = parse_approach_episode_id(episode_id)
        episode = simulate_attempt(workcell, seed, attempt, operator, object_ids)
        if episode is None:
            raise DatasetError(f"{episode_id} no longer reaches a pre-grasp (simulator changed?)")
        episodes.append(episode)
    return episodes
