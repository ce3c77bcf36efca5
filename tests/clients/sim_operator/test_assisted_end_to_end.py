"""Simulated operators in the assisted modes, through a real server, sockets, simulator and DB.

``assist-manual``: the operator drives near the can, presses "grasp", holds still while the
shipped grasp policy grasps and lifts, carries the held can (the arm follows the operator, the
hand holds the policy's grasp), opens the hand to release. Checked in the recorded episode's
per-step provenance and in the database's control segments and events.

``assist-neural``: the switcher's probability is recorded on every step, and what the operator
reports (hand-overs by the switcher, or giving up waiting and grasping alone) is what the
recording shows.
"""

from __future__ import annotations

import asyncio
import time
import uuid
from collections.abc import Iterator
from itertools import groupby

import numpy as np
import pytest

from clients.sim_operator import OperatorConfig, run_operator
from clients.sim_operator.assisted import AssistHabits
from protocol.rotations import angle_between, quaternion_to_matrix
from server.launcher import ServerProcess
from storage.db import Database, EpisodeFilter, list_control_segments, list_episodes, list_events
from storage.recording import read_episode

# pick_place seed 5 puts a can (cylinder_00) where the grasp policy shipped then
# (grasp-909d08f1753c) lifted it in every run measured while writing this (6 of 6, VR and
# controller), as the one shipped now did in every full-suite run since; the operator also retries one
# failed hand-over, as a person would, before grasping alone. Under load the same seed has
# ended otherwise twice in recent full-suite runs (once knocked off the table), hence
# `_play_a_policy_success`.
SEED = 5
N_ARM = 7


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    process = ServerProcess(tmp_path_factory.mktemp("tandem-assisted"))
    with process.running():
        yield process


def _play(server: ServerProcess, mode: str, habits: AssistHabits | None = None) -> dict:
    config = OperatorConfig(server=server.base_url, task="pick_place", mode=mode, device="vr",
                            episodes=1, seed=SEED, binary=True, habits=habits or AssistHabits())
    summary = asyncio.run(asyncio.wait_for(run_operator(config), timeout=240))
    result = summary.as_dict()
    assert result["ok"], result["run_error"]
    return result


def _play_a_policy_success(server: ServerProcess, mode: str, habits: AssistHabits | None = None,
                           tries: int = 3) -> dict:
    """`_play` until an episode succeeded on the policy's grasp, at most `tries` sessions of the
    same seed. The sessions run in real time beside the rest of the suite, and on a loaded
    machine the same seed now and then ends otherwise (a failed close, the object knocked off the
    table); these tests check the flow of a successful hand-over, not how often one succeeds,
    which `tandem eval modes` measures. A broken flow fails every try."""
    outcomes = []
    for _ in range(tries):
        result = _play(server, mode, habits)
        episode = result["episodes"][0]
        if (episode["outcome"] == "succeeded" and episode["assist"]["policy_lifts"] >= 1
                and episode["assist"]["self_grasps"] == 0):
            return result
        outcomes.append((episode["outcome"], episode["reason"], episode["assist"]))
    raise AssertionError(f"no success on the policy's grasp in {tries} sessions: {outcomes}")


def _recording(server: ServerProcess, session_id: str) -> tuple[list, list]:
    paths = sorted(server.data_dir.rglob(f"{session_id}-0000.mcap"))
    assert paths, f"no recording of {session_id} under {server.data_dir}"
    _, steps, events = read_episode(paths[0])
    return list(steps), events


def _segments(steps: list) -> list[tuple[str, str, int, int]]:
    """(source, trigger, first step index, end index) runs of the recorded steps."""
    runs, index = [], 0
    for (source, trigger), group in groupby(steps, key=lambda s: (s.control_source, s.trigger)):
        n = len(list(group))
        runs.append((source, trigger, index, index + n))
        index += n
    return runs


def _database_rows(server: ServerProcess, session_id: str, timeout_s: float = 10.0):
    """The episode's control segments and the session's events, once the journal wrote them."""
    database = Database.open(f"sqlite:///{server.data_dir / 'tandem.db'}")
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            with database.read() as tx:
                episodes = list_episodes(tx, EpisodeFilter(session_id=uuid.UUID(session_id)))
                events = list_events(tx, session_id=session_id)
                segments = (list_control_segments(tx, episodes[0].id) if episodes else [])
                if any(e.kind == "episode_end" for e in events) or time.monotonic() > deadline:
                    return episodes, segments, events
            time.sleep(0.2)
    finally:
        database.engine.dispose()


@pytest.mark.slow
def test_assist_manual_hand_over_hold_release(server: ServerProcess) -> None:
    result = _play_a_policy_success(server, "assist-manual")
    episode = result["episodes"][0]
    assert episode["outcome"] == "succeeded", episode
    assert episode["assist"]["policy_lifts"] == 1 and episode["assist"]["self_grasps"] == 0
    assert 1 <= episode["assist"]["grasp_requests"] <= 2

    steps, events = _recording(server, result["session_id"])
    runs = _segments(steps)
    sources = [(source, trigger) for source, trigger, _, _ in runs]
    first_policy = sources.index(("policy:grasp", "manual"))
    assert ("human", "manual") in sources[:first_policy]  # the operator drove there
    # The last hand-over is the one that lifted: the policy drove, then the human again.
    last_policy = len(sources) - 1 - sources[::-1].index(("policy:grasp", "manual"))
    assert sources[last_policy + 1] == ("human", "manual")
    policy_steps = steps[runs[last_policy][2]:runs[last_policy][3]]
    assert all(s.policy_proposal is not None and s.operator_input is None for s in policy_steps)

    changes = [e for e in events if e.kind == "control_change"]
    held = next(e for e in changes if e.payload.get("state") == "human+grasp_held")
    released = next(e for e in changes if e.payload.get("previous_state") == "human+grasp_held"
                    and e.payload.get("signal") == "hand_released")
    assert held.payload["previous_state"] == "policy:grasp" and held.payload["hand_held"] is True
    assert released.payload["state"] == "human" and released.payload["hand_held"] is False
    holding = [s for s in steps if held.episode_step <= s.episode_step < released.episode_step]
    assert len(holding) > 20 and {s.control_source for s in holding} == {"human"}
    hand = np.stack([s.action[N_ARM:] for s in holding])
    assert np.ptp(hand, axis=0).max() < 1e-9  # the hand held the policy's grasp...
    ee = np.stack([s.ee_pose[:3] for s in holding])
    assert np.linalg.norm(ee[-1] - ee[0]) > 0.05  # ...while the arm followed the operator
    assert all(s.operator_input is not None for s in holding)
    # From the release on (the task may succeed, ending the episode, a few steps after it).
    after = [s for s in steps if s.episode_step >= released.episode_step]
    assert after and np.abs(after[-1].action[N_ARM:] - hand[0]).max() > 0.1  # the hand opened

    episodes, segments, db_events = _database_rows(server, result["session_id"])
    assert episodes[0].status == "succeeded"
    db_sources = [(str(s.source), s.trigger) for s in segments]
    policy_at = db_sources.index(("policy:grasp", "manual"))
    assert ("human", "manual") in db_sources[policy_at + 1:]
    kinds = [e.kind for e in db_events]
    assert "control_change" in kinds and "episode_end" in kinds


def _fingers_moved_before_the_press(steps: list, first_policy: int) -> np.ndarray:
    """How far the robot hand's joints were, at each step before the press, from where they
    were an eighth of the way in (the first steps are the robot taking the operator's hand)."""
    fingers = np.stack([s.action[N_ARM:] for s in steps[:first_policy]])
    return np.abs(fingers - fingers[len(fingers) // 8]).max(axis=1)


def _while_waiting_for_the_switcher(steps: list) -> tuple[list, bool]:
    """(the steps the operator waited for the switcher, whether it took over then): up to its
    take-over or to the end of the hold, whichever came first. The hold is the first 1.5 s of a
    still hand after the reach (the wait is 2 s; the settling pauses between movements are
    shorter). A switcher may also take over later, during the operator's own grasp."""
    policy = next((i for i, s in enumerate(steps) if s.control_source == "policy:grasp"), None)
    ee = np.stack([s.ee_pose[:3] for s in steps])
    window = 30
    held = [k for k in range(len(steps) - window)
            if np.linalg.norm(ee[k] - ee[0]) > 0.05  # after the reach, not before it
            and np.ptp(ee[k:k + window], axis=0).max() < 0.01]
    hold_end = held[0] + window if held else None
    assert policy is not None or hold_end is not None, \
        "no 1.5 s of a still hand before the operator grasped alone"
    if policy is not None and (hold_end is None or policy <= hold_end):
        return steps[:policy], True
    assert hold_end is not None
    return steps[:hold_end], False


def _rotation(pose7: np.ndarray) -> np.ndarray:
    return quaternion_to_matrix(pose7[3:7])  # ee poses are xyz + wxyz


@pytest.mark.slow
def test_assist_manual_pressed_over_the_object_with_the_wrist_as_it_is(
        server: ServerProcess) -> None:
    result = _play_a_policy_success(server, "assist-manual", AssistHabits(press_at="object"))
    episode = result["episodes"][0]
    assert episode["outcome"] == "succeeded", episode
    assert episode["assist"]["policy_lifts"] == 1 and episode["assist"]["self_grasps"] == 0
    steps, _ = _recording(server, result["session_id"])
    first_policy = next(i for i, s in enumerate(steps) if s.control_source == "policy:grasp")
    start, pressed = steps[0], steps[first_policy]
    # The operator brought the hand over the object without turning the wrist (tremor and
    # tracking only): the policy turned it, in its own hand-over.
    assert np.degrees(angle_between(_rotation(start.ee_pose), _rotation(pressed.ee_pose))) < 15
    assert np.linalg.norm(pressed.ee_pose[:3] - start.ee_pose[:3]) > 0.05
    target = pressed.object_poses[episode["target_object"]]
    assert np.linalg.norm(pressed.ee_pose[:2] - np.asarray(target[:2])) < 0.12
    after = steps[first_policy:]
    turned = max(angle_between(_rotation(pressed.ee_pose), _rotation(s.ee_pose)) for s in after)
    assert np.degrees(turned) > 30
    # Without `preshape_on_reach` the hand stays open until the press (tracking noise only).
    moved = _fingers_moved_before_the_press(steps, first_policy)
    assert moved[len(moved) // 8:].max() < 0.15


@pytest.mark.slow
def test_assist_manual_pressed_ahead_of_the_arrival_while_the_robot_still_moves(
        server: ServerProcess) -> None:
    result = _play(server, "assist-manual", AssistHabits(press_at="object", press_lead_s=0.3))
    episode = result["episodes"][0]
    assert episode["assist"]["grasp_requests"] >= 1
    steps, _ = _recording(server, result["session_id"])
    first_policy = next(i for i, s in enumerate(steps) if s.control_source == "policy:grasp")
    ee = np.stack([s.ee_pose[:3] for s in steps[:first_policy + 1]])
    # 0.3 s before the end of a min-jerk reach the hand still moves at over half its mean
    # speed; a press on sight comes once the robot is seen there (1.3 mm a frame when this
    # test was run with no lead).
    per_frame = np.linalg.norm(np.diff(ee[-4:], axis=0), axis=1)
    assert per_frame.mean() > 0.002, per_frame


@pytest.mark.slow
def test_assist_neural_operator_can_hold_over_the_object_with_the_wrist_as_it_is(
        server: ServerProcess) -> None:
    result = _play(server, "assist-neural", AssistHabits(neural_hold_at="object"))
    episode = result["episodes"][0]
    steps, _ = _recording(server, result["session_id"])
    # Until the switcher took over, or for the first 2 s hold (then the operator aims its own
    # grasp and turns the wrist), the wrist stayed as it was and the hand came over the object.
    waited, took_over = _while_waiting_for_the_switcher(steps)
    if not took_over:
        assert episode["assist"]["self_grasps"] >= 1
    start, last = waited[0], waited[-1]
    assert np.degrees(angle_between(_rotation(start.ee_pose), _rotation(last.ee_pose))) < 15
    target = last.object_poses[episode["target_object"]]
    assert np.linalg.norm(last.ee_pose[:2] - np.asarray(target[:2])) < 0.12


@pytest.mark.slow
def test_assist_manual_hand_formed_on_the_way_in_before_the_press(server: ServerProcess) -> None:
    result = _play(server, "assist-manual", AssistHabits(preshape_on_reach=True))
    episode = result["episodes"][0]
    assert episode["assist"]["grasp_requests"] >= 1
    steps, _ = _recording(server, result["session_id"])
    first_policy = next(i for i, s in enumerate(steps) if s.control_source == "policy:grasp")
    # The robot hand followed the operator's: open once it took the operator's hand (the first
    # frames), curled by the press, and the curling came in the later part of the approach.
    moved = _fingers_moved_before_the_press(steps, first_policy)
    assert moved[-1] > 0.3
    assert moved[len(moved) // 4] < 0.3 * moved[-1]


@pytest.mark.slow
def test_assist_neural_records_the_switcher_and_what_the_operator_did(
        server: ServerProcess) -> None:
    result = _play(server, "assist-neural")
    episode = result["episodes"][0]
    steps, events = _recording(server, result["session_id"])
    assert steps and all(s.switch_prob is not None and 0.0 <= s.switch_prob <= 1.0
                         for s in steps)
    switched = [r for r in _segments(steps) if r[:2] == ("policy:grasp", "switcher")]
    announced = [e for e in events if e.kind == "control_change"
                 and e.payload.get("source") == "policy:grasp"
                 and e.payload.get("trigger") == "switcher"]
    # The operator counts the take-overs the server announced, so it agrees with the recording
    # even about one so brief (seen once, 6 steps) that it ended before the operator looked.
    # (A take-over that failed within its first step, finding no candidate, has no steps.)
    assert episode["assist"]["switcher_handovers"] == len(announced) >= len(switched)
    assert episode["assist"]["grasp_requests"] == 0  # nobody pressed a button in this mode
    if not announced:
        # The switcher never crossed 0.9: the operator waited, then grasped alone.
        assert max(s.switch_prob for s in steps) <= 0.9
        assert episode["assist"]["self_grasps"] >= 1
        assert {s.control_source for s in steps} <= {"human", "hold"}


@pytest.mark.slow
def test_assist_neural_operator_forms_the_hand_on_the_way_in_too(server: ServerProcess) -> None:
    result = _play(server, "assist-neural", AssistHabits(preshape_on_reach=True))
    steps, _ = _recording(server, result["session_id"])
    policy = [i for i, s in enumerate(steps) if s.control_source == "policy:grasp"]
    before = steps[:policy[0]] if policy else steps
    moved = _fingers_moved_before_the_press(before, len(before))
    if policy:
        # The switcher took over: by then the operator's hand was formed.
        assert moved[-1] > 0.3
        return
    # It did not: the operator held the formed hand still where it waits for the switcher
    # (not re-opened to the teleop pre-shape), then grasped alone. Look for that hold.
    ee = np.stack([s.ee_pose[:3] for s in before])
    window = 20  # 1 s at 20 Hz of the 2 s the operator waits
    held = [k for k in range(len(before) - window)
            if np.ptp(ee[k:k + window], axis=0).max() < 0.01
            and moved[k:k + window].min() > 0.3 and np.ptp(moved[k:k + window]) < 0.1]
    assert held, "no second of a still, formed hand before the operator grasped alone"


@pytest.mark.slow
def test_assist_neural_operator_can_hold_at_the_hover_point(server: ServerProcess) -> None:
    """With ``neural_hold_at="hover"`` the operator waits for the switcher where an
    assist-manual operator pressing at the hover would press: the palm stays well above the
    object until the switcher takes over or the wait is over (the pre-grasp hold descends
    first)."""
    result = _play(server, "assist-neural",
                   AssistHabits(preshape_on_reach=True, neural_hold_at="hover"))
    episode = result["episodes"][0]
    steps, _ = _recording(server, result["session_id"])
    waited, _ = _while_waiting_for_the_switcher(steps)
    target = episode["target_object"]
    above = [s.ee_pose[2] - s.object_poses[target][2] for s in waited]
    # The hover is 10-12 cm over the pre-grasp: held there the palm was ~17 cm over the
    # object's centre, held at the pre-grasp ~6 cm (measured while writing this).
    assert min(above) > 0.12, min(above)
