"""Simulated operators in the assisted modes, through a real server, sockets, simulator and DB.

``assist-manual``: the operator drives near the can, presses "grasp", holds still while the
shipped grasp policy grasps and lifts, carries the held can (the arm follows the operator, the
hand holds the policy's grasp), opens the hand to release. Checked in the recorded episode's
per-step provenance and in the database's control segments and events.

``assist-neural``: the switcher's probability is recorded on every step, it takes over at the
first probability above the threshold, and what the operator reports (hand-overs by the
switcher, or giving up waiting and grasping alone) is what the recording shows.

Every test plays fixed seeds once and counts: the flow is checked on every episode it applies
to, and the episodes it needs (a success on the policy's grasp, a switcher take-over) must be at
least a stated number of those played. Nothing is replayed until it passes. The habits that
`tandem eval modes` uses (press, or hold for the switcher, over the object) are checked on the
recordings of the shared Table I run (``conftest.table_i_run``, pick_place seeds 0-7, whose
counts `test_assisted_floor.py` holds to the documented rates); the other habits play their own
seeds here.
"""

from __future__ import annotations

import asyncio
import time
import uuid
from itertools import groupby
from pathlib import Path

import numpy as np
import pytest

from clients.sim_operator import OperatorConfig, run_operator
from clients.sim_operator.assisted import AssistHabits
from clients.sim_operator.episode import EpisodeLimits
from protocol.rotations import angle_between, quaternion_to_matrix
from protocol.vocabulary import EventKind, canonical_event_kind
from server.launcher import ServerProcess
from storage.db import Database, EpisodeFilter, list_control_segments, list_episodes, list_events
from storage.recording import read_episode
from tests.clients.sim_operator.conftest import TableIRun
from tests.clients.sim_operator.test_assisted_floor import (
    MANUAL_LIFTED_FLOOR,
    NEURAL_SWITCHER_FLOOR,
)

# pick_place seeds 5-7: a can (cylinder_00), a convex hull and a sphere. With the default habits
# (press at the hover) the shipped grasp policy lifted all three and the task succeeded, in
# the runs measured while writing this (on the 2-core machine, beside other jobs).
SEED = 5
N_ARM = 7
SWITCH_THRESHOLD = 0.9  # the server's default (TANDEM_SWITCH_THRESHOLD unset)


def _play(server: ServerProcess, mode: str, habits: AssistHabits | None = None, *,
          episodes: int = 1, patience_s: float | None = None) -> dict:
    limits = EpisodeLimits() if patience_s is None else EpisodeLimits(patience_s=patience_s)
    config = OperatorConfig(server=server.base_url, api_key=server.api_key, task="pick_place",
                            mode=mode, device="vr",
                            episodes=episodes, seed=SEED, binary=True,
                            habits=habits or AssistHabits(), limits=limits)
    summary = asyncio.run(asyncio.wait_for(run_operator(config), timeout=120 + 120 * episodes))
    result = summary.as_dict()
    assert result["ok"], result["run_error"]
    assert [e["seed"] for e in result["episodes"]] == list(range(SEED, SEED + episodes))
    return result


def _policy_success(episode: dict) -> bool:
    """Succeeded on the policy's grasp: it lifted, and the operator never grasped alone."""
    return (episode["outcome"] == "succeeded" and episode["assist"]["policy_lifts"] >= 1
            and episode["assist"]["self_grasps"] == 0)


def _outcomes(result: dict) -> list:
    return [(e["seed"], e["target_object"], e["outcome"], e["assist"]) for e in result["episodes"]]


def _read(path: Path) -> tuple[list, list]:
    _, steps, events = read_episode(path)
    return list(steps), events


def _recording(server: ServerProcess, session_id: str, index: int = 0) -> tuple[list, list]:
    paths = sorted(server.data_dir.rglob(f"{session_id}-{index:04d}.mcap"))
    assert paths, f"no recording {session_id}-{index:04d} under {server.data_dir}"
    return _read(paths[0])


def _segments(steps: list) -> list[tuple[str, str, int, int]]:
    """(source, trigger, first step index, end index) runs of the recorded steps."""
    runs, index = [], 0
    for (source, trigger), group in groupby(steps, key=lambda s: (s.control_source, s.trigger)):
        n = len(list(group))
        runs.append((source, trigger, index, index + n))
        index += n
    return runs


def _database_rows(server: ServerProcess, session_id: str, index: int, timeout_s: float = 10.0):
    """Episode `index` of the session, its control segments and its events, once the journal
    wrote them."""
    database = Database.open(f"sqlite:///{server.data_dir / 'tandem.db'}")
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            with database.read() as tx:
                episodes = [e for e in list_episodes(tx, EpisodeFilter(
                    session_id=uuid.UUID(session_id), limit=None)) if e.index_in_session == index]
                segments = list_control_segments(tx, episodes[0].id) if episodes else []
                events = list_events(tx, episode_id=episodes[0].id) if episodes else []
                if any(e.kind == "episode_end" for e in events) or time.monotonic() > deadline:
                    return episodes, segments, events
            time.sleep(0.2)
    finally:
        database.engine.dispose()


def _check_hand_over_hold_release(server: ServerProcess, session_id: str, index: int,
                                  episode: dict) -> None:
    """The flow of an episode that succeeded on the policy's grasp, in its recording and in
    the database."""
    assert episode["assist"]["policy_lifts"] == 1, episode
    assert 1 <= episode["assist"]["grasp_requests"] <= 2, episode

    steps, events = _recording(server, session_id, index)
    runs = _segments(steps)
    sources = [(source, trigger) for source, trigger, _, _ in runs]
    first_policy = sources.index(("policy:grasp", "manual"))
    assert ("human", "manual") in sources[:first_policy]  # the operator drove there
    # The last hand-over is the one that lifted: the policy drove, then the human again.
    last_policy = len(sources) - 1 - sources[::-1].index(("policy:grasp", "manual"))
    assert sources[last_policy + 1] == ("human", "manual")
    policy_steps = steps[runs[last_policy][2]:runs[last_policy][3]]
    assert all(s.policy_proposal is not None and s.operator_input is None for s in policy_steps)

    changes = [e for e in events if e.kind == EventKind.CONTROL]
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

    episodes, segments, db_events = _database_rows(server, session_id, index)
    assert episodes[0].status == "succeeded"
    db_sources = [(str(s.source), s.trigger) for s in segments]
    policy_at = db_sources.index(("policy:grasp", "manual"))
    assert ("human", "manual") in db_sources[policy_at + 1:]
    kinds = [e.kind for e in db_events]
    assert EventKind.CONTROL in kinds and EventKind.EPISODE_END in kinds


@pytest.mark.slow
def test_assist_manual_hand_over_hold_release(assisted_server: ServerProcess) -> None:
    # Seeds 5 and 6 once each. The documented cell lifted 60 of 62 hand-overs and succeeded
    # 60/60 (docs/benchmarks.md, Table I); 2 (0.968 - 2 * 0.125) = 1.4 -> at least 1 of the 2
    # must succeed on the policy's grasp (measured: 2 of 2, and seed 7 too), and every one that
    # does is checked.
    result = _play(assisted_server, "assist-manual", episodes=2)
    episodes = result["episodes"]
    assert all(e["assist"]["grasp_requests"] >= 1 for e in episodes), _outcomes(result)
    assert all(e["assist"]["switcher_handovers"] == 0 for e in episodes)
    policy_successes = [i for i, e in enumerate(episodes) if _policy_success(e)]
    assert len(policy_successes) >= 1, _outcomes(result)
    for index in policy_successes:
        _check_hand_over_hold_release(assisted_server, result["session_id"], index,
                                      episodes[index])


def _fingers_moved_before_the_press(steps: list, first_policy: int) -> np.ndarray:
    """How far the robot hand's joints were, at each step before the press, from where they
    were an eighth of the way in (the first steps are the robot taking the operator's hand)."""
    fingers = np.stack([s.action[N_ARM:] for s in steps[:first_policy]])
    return np.abs(fingers - fingers[len(fingers) // 8]).max(axis=1)


FORMED = 0.3
"""rad of finger flexion (the most flexed of index to pinky) of a formed hand: an open one reads
0.04-0.10, the hand formed on the way in 0.4-1.1 at the press or take-over (when measured)."""


def _finger_flexion(steps: list) -> np.ndarray:
    """The robot hand's flexion at each step: its most flexed finger, index to pinky (0: open).
    Unlike the motion from an early frame (`_fingers_moved_before_the_press`) it reads a formed
    hand as formed even when the episode began with one (a session's next episode starts from
    the hand its operator ended the last with)."""
    return np.stack([s.action[N_ARM + 1:N_ARM + 5] for s in steps]).max(axis=1)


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
        table_i_run: TableIRun) -> None:
    # The Table I run's assist-manual cell presses over the object (`tandem eval modes`'
    # default): every episode it played that succeeded on the policy's grasp is checked, and
    # there must be at least the floor's count of them (test_assisted_floor.py).
    records = table_i_run.cell("assist-manual-vr")
    checked = [r for r in records if r.success and r.assist["policy_lifts"] >= 1
               and r.assist["self_grasps"] == 0]
    assert len(checked) >= MANUAL_LIFTED_FLOOR, [(r.seed, r.outcome, r.assist) for r in records]
    for record in checked:
        steps, _ = _read(table_i_run.recording(record))
        first_policy = next(i for i, s in enumerate(steps) if s.control_source == "policy:grasp")
        start, pressed = steps[0], steps[first_policy]
        # The operator brought the hand over the object without turning the wrist (tremor and
        # tracking only): the policy turned it, in its own hand-over.
        tilt = np.degrees(angle_between(_rotation(start.ee_pose), _rotation(pressed.ee_pose)))
        assert tilt < 15, (record.seed, tilt)
        assert np.linalg.norm(pressed.ee_pose[:3] - start.ee_pose[:3]) > 0.05, record.seed
        target = pressed.object_poses[record.target_object]
        assert np.linalg.norm(pressed.ee_pose[:2] - np.asarray(target[:2])) < 0.12, record.seed
        after = steps[first_policy:]
        turned = max(angle_between(_rotation(pressed.ee_pose), _rotation(s.ee_pose))
                     for s in after)
        assert np.degrees(turned) > 30, (record.seed, np.degrees(turned))
        # Without `preshape_on_reach` the hand stays open until the press (tracking noise only):
        # over the last three quarters of the approach its joints stay within 0.15 rad (0.05-0.06
        # on these seeds when measured). The first quarter is the robot hand, rate-limited,
        # still coming to the operator's open hand: an approach of ~2 s (40 steps) is not over
        # that within its first eighth (the thumb then moved another 0.1-0.3 rad).
        fingers = np.stack([s.action[N_ARM:] for s in steps[:first_policy]])
        spread = np.ptp(fingers[len(fingers) // 4:], axis=0).max()
        assert spread < 0.15, (record.seed, spread)


@pytest.mark.slow
def test_assist_manual_pressed_ahead_of_the_arrival_while_the_robot_still_moves(
        assisted_server: ServerProcess) -> None:
    result = _play(assisted_server, "assist-manual",
                   AssistHabits(press_at="object", press_lead_s=0.3))
    episode = result["episodes"][0]
    assert episode["assist"]["grasp_requests"] >= 1
    assert episode["assist"]["policy_grasps"] >= 1, _outcomes(result)  # the press was taken
    steps, _ = _recording(assisted_server, result["session_id"])
    first_policy = next(i for i, s in enumerate(steps) if s.control_source == "policy:grasp")
    ee = np.stack([s.ee_pose[:3] for s in steps[:first_policy + 1]])
    # 0.3 s before the end of a min-jerk reach the hand still moves at over half its mean
    # speed; a press on sight comes once the robot is seen there (1.3 mm a frame when this
    # test was run with no lead).
    per_frame = np.linalg.norm(np.diff(ee[-4:], axis=0), axis=1)
    assert per_frame.mean() > 0.002, per_frame


def _check_switcher_take_over(steps: list) -> None:
    """The switcher took the robot at the first streamed probability above the threshold."""
    first = next(i for i, s in enumerate(steps)
                 if (s.control_source, s.trigger) == ("policy:grasp", "switcher"))
    assert steps[first].switch_prob > SWITCH_THRESHOLD, steps[first].switch_prob
    streamed = [s.switch_prob for s in steps[:first] if s.control_source == "human"]
    assert streamed and max(streamed) <= SWITCH_THRESHOLD, max(streamed, default=None)


@pytest.mark.slow
def test_assist_neural_operator_can_hold_over_the_object_with_the_wrist_as_it_is(
        table_i_run: TableIRun) -> None:
    # The Table I run's assist-neural cell holds over the object (`tandem eval modes`' default).
    # In every episode: until the switcher took over, or for the first 2 s hold (then the
    # operator aims its own grasp and turns the wrist), the wrist stayed as it was and the hand
    # came over the object. The switcher must have taken over during that hold in at least the
    # floor's count of episodes (test_assisted_floor.py).
    records = table_i_run.cell("assist-neural-vr")
    took_over_in = []
    for record in records:
        steps, _ = _read(table_i_run.recording(record))
        waited, took_over = _while_waiting_for_the_switcher(steps)
        if took_over:
            took_over_in.append(record.seed)
        else:  # the operator aimed its own grasp, or the switcher took over after the hold
            # (on a loaded machine the switcher's frame can come after the 2 s wait)
            assert record.assist["self_grasps"] + record.assist["switcher_handovers"] >= 1, (
                record.seed, record.assist)
        start, last = waited[0], waited[-1]
        tilt = np.degrees(angle_between(_rotation(start.ee_pose), _rotation(last.ee_pose)))
        assert tilt < 15, (record.seed, tilt)
        target = last.object_poses[record.target_object]
        assert np.linalg.norm(last.ee_pose[:2] - np.asarray(target[:2])) < 0.12, record.seed
    assert len(took_over_in) >= NEURAL_SWITCHER_FLOOR, took_over_in


@pytest.mark.slow
def test_assist_manual_hand_formed_on_the_way_in_before_the_press(
        assisted_server: ServerProcess) -> None:
    result = _play(assisted_server, "assist-manual", AssistHabits(preshape_on_reach=True))
    episode = result["episodes"][0]
    assert episode["assist"]["grasp_requests"] >= 1
    assert episode["assist"]["policy_grasps"] >= 1, _outcomes(result)  # the press was taken
    steps, _ = _recording(assisted_server, result["session_id"])
    first_policy = next(i for i, s in enumerate(steps) if s.control_source == "policy:grasp")
    # The robot hand followed the operator's: open once it took the operator's hand (the first
    # frames), curled by the press, and the curling came in the later part of the approach.
    moved = _fingers_moved_before_the_press(steps, first_policy)
    assert moved[-1] > 0.3
    assert moved[len(moved) // 4] < 0.3 * moved[-1]


@pytest.mark.slow
def test_assist_neural_records_the_switcher_and_what_the_operator_did(
        table_i_run: TableIRun) -> None:
    # On every episode of the Table I run's assist-neural cell (the default habits).
    records = table_i_run.cell("assist-neural-vr")
    announced_in = []
    for record in records:
        steps, events = _read(table_i_run.recording(record))
        assert steps and all(s.switch_prob is not None and 0.0 <= s.switch_prob <= 1.0
                             for s in steps), record.seed
        switched = [r for r in _segments(steps) if r[:2] == ("policy:grasp", "switcher")]
        announced = [e for e in events if canonical_event_kind(e.kind) == EventKind.CONTROL
                     and e.payload.get("source") == "policy:grasp"
                     and e.payload.get("trigger") == "switcher"]
        # The operator counts the take-overs the server announced, so it agrees with the
        # recording even about one so brief (seen once, 6 steps) that it ended before the
        # operator looked. (A take-over that failed within its first step, finding no
        # candidate, has no steps.)
        assert record.assist["switcher_handovers"] == len(announced) >= len(switched), \
            record.seed
        assert record.assist["grasp_requests"] == 0  # nobody pressed a button in this mode
        if switched:
            _check_switcher_take_over(steps)
            announced_in.append(record.seed)
        elif not announced:
            # The switcher never crossed 0.9: the operator waited, then grasped alone.
            assert max(s.switch_prob for s in steps) <= SWITCH_THRESHOLD, record.seed
            assert record.assist["self_grasps"] >= 1
            assert {s.control_source for s in steps} <= {"human", "hold"}
    # The switcher took over (with steps in the recording) in at least the floor's count.
    assert len(announced_in) >= NEURAL_SWITCHER_FLOOR, announced_in


@pytest.mark.slow
def test_assist_neural_operator_forms_the_hand_on_the_way_in_too(
        assisted_server: ServerProcess) -> None:
    # Seeds 5-7 once each. The shipped switcher learnt from recordings whose hand stayed open
    # until the press, and with a formed hand it took over in 2 of these 3 (seeds 6 and 7, this
    # machine): there is no documented rate for this habit, so the floor is that measurement
    # less a margin, at least 1 of 3. The patience bounds an episode the operator grasps alone.
    result = _play(assisted_server, "assist-neural", AssistHabits(preshape_on_reach=True),
                   episodes=3, patience_s=30.0)
    took_over = 0
    for index, episode in enumerate(result["episodes"]):
        steps, _ = _recording(assisted_server, result["session_id"], index)
        policy = [i for i, s in enumerate(steps) if s.control_source == "policy:grasp"]
        before = steps[:policy[0]] if policy else steps
        flexion = _finger_flexion(before)
        if policy:
            # The switcher took over: by then the operator's hand was formed.
            assert flexion[-1] > FORMED, (episode["seed"], flexion[-1])
            _check_switcher_take_over(steps)
            took_over += 1
            continue
        # It did not: the operator held the formed hand still where it waits for the switcher
        # (not re-opened to the teleop pre-shape), then grasped alone. Look for that hold.
        assert episode["assist"]["self_grasps"] >= 1, episode
        ee = np.stack([s.ee_pose[:3] for s in before])
        window = 20  # 1 s at 20 Hz of the 2 s the operator waits
        held = [k for k in range(len(before) - window)
                if np.ptp(ee[k:k + window], axis=0).max() < 0.01
                and flexion[k:k + window].min() > FORMED and np.ptp(flexion[k:k + window]) < 0.1]
        assert held, f"seed {episode['seed']}: no second of a still, formed hand before the " \
                     "operator grasped alone"
    assert took_over >= 1, _outcomes(result)


@pytest.mark.slow
def test_assist_neural_operator_can_hold_at_the_hover_point(
        assisted_server: ServerProcess) -> None:
    """With ``neural_hold_at="hover"`` the operator waits for the switcher where an
    assist-manual operator pressing at the hover would press: the palm stays well above the
    object until the switcher takes over or the wait is over (the pre-grasp hold descends
    first).

    The shipped switcher learnt its presses over the object, not at the hover, and it took over
    in none of seeds 5-7 held there (this machine): no take-over count can be asked of it here.
    What is asked is the operator's side: it held still at the hover for the whole wait before
    grasping alone (or the switcher took over during that hold)."""
    result = _play(assisted_server, "assist-neural",
                   AssistHabits(preshape_on_reach=True, neural_hold_at="hover"), patience_s=20.0)
    episode = result["episodes"][0]
    steps, _ = _recording(assisted_server, result["session_id"])
    waited, took_over = _while_waiting_for_the_switcher(steps)
    target = episode["target_object"]
    above = [s.ee_pose[2] - s.object_poses[target][2] for s in waited]
    # The hover is 10-12 cm over the pre-grasp: held there the palm was ~17 cm over the
    # object's centre, held at the pre-grasp ~6 cm (measured while writing this).
    assert min(above) > 0.12, min(above)
    if took_over:
        _check_switcher_take_over(steps)
        return
    assert episode["assist"]["self_grasps"] >= 1, episode
    # The whole 2 s wait (switch_wait_s) was spent still at the hover: 38 of its 40 steps.
    ee = np.stack([s.ee_pose[:3] for s in steps])
    hold_start = len(waited) - 30
    still = hold_start
    while still < len(steps) and np.ptp(ee[hold_start:still + 1], axis=0).max() < 0.01:
        still += 1
    assert still - hold_start >= 38, still - hold_start
    assert min(s.ee_pose[2] - s.object_poses[target][2] for s in steps[hold_start:still]) > 0.12
