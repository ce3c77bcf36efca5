"""The operator WebSocket through real sockets: auth both ways, limits, errors, resume, holds."""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
import time

import numpy as np
import pytest
import websockets

from protocol import PROTOCOL_VERSION, CloseCode, HandInput, Hello, Pose, encode
from sim.teleop.synthetic_hand import synthetic_hand
from tests.server.live_server import LiveServer, api_client
from tests.server.operator_socket import OperatorSocket


def run(coroutine):
    return asyncio.run(coroutine)


def join(server: LiveServer, session: dict, **kwargs):
    return OperatorSocket.join(server.ws_url, session["id"], session["operator_token"], **kwargs)


# --------------------------------------------------------------------------- auth and handshake


def test_hello_token_gets_a_welcome_describing_the_session(live_server, session) -> None:
    async def scenario() -> None:
        operator = await join(live_server, session)
        welcome = operator.welcome
        assert welcome.v == PROTOCOL_VERSION and welcome.session_id == session["id"]
        assert (welcome.task, welcome.robot, welcome.mode) == ("pick_place", "xarm7_ability",
                                                              "teleop")
        assert welcome.control_hz == 20.0 and welcome.state_hz == 20.0
        assert welcome.joint_names[:7] == [f"joint{i}" for i in range(1, 8)]
        assert {"base", "tracking", "wrist"} <= set(welcome.frames)
        assert welcome.limits["stale_input_ms"] == 200.0
        assert welcome.limits["hello_timeout_s"] == 1.0  # what this test server runs with
        rotation = np.array(welcome.alignment.rotation).reshape(3, 3)
        np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
        assert welcome.resumed is False and welcome.resume_token
        state = await operator.state()
        assert len(state.qpos) == len(welcome.joint_names)
        assert state.episode == 0
        await operator.close()

    run(scenario())


def test_bearer_header_authenticates_a_native_client(live_server, session) -> None:
    async def scenario() -> None:
        headers = {"Authorization": f"Bearer {session['operator_token']}"}
        operator = await OperatorSocket.join(live_server.ws_url, session["id"], None,
                                             headers=headers)
        assert operator.welcome.type == "welcome"
        await operator.close()

    run(scenario())


@pytest.mark.parametrize(
    ("token", "headers"),
    [("wrong-token", None), (None, None), (None, {"Authorization": "Basic dXNlcjpwdw=="}),
     (None, {"Authorization": "Bearer wrong-token"})],
    ids=["wrong-hello-token", "no-token", "not-bearer", "wrong-bearer"],
)
def test_bad_credentials_close_with_auth_failed(live_server, session, token, headers) -> None:
    async def scenario() -> None:
        operator = await OperatorSocket.open(live_server.ws_url, session["id"], headers=headers)
        await operator.send_raw(encode(Hello(v=1, seq=0, t=0.0, session_id=session["id"],
                                             token=token)))
        code, messages = await operator.closed()
        assert code == CloseCode.AUTH_FAILED
        assert [m.code for m in messages] == ["auth_failed"] and messages[0].fatal

    run(scenario())


def test_no_hello_in_time_closes_with_auth_timeout(live_server, session) -> None:
    async def scenario() -> None:
        operator = await OperatorSocket.open(live_server.ws_url, session["id"])
        code, messages = await operator.closed(timeout=10)
        assert code == CloseCode.AUTH_TIMEOUT
        assert messages[0].code == "auth_timeout"

    run(scenario())


def test_first_message_must_be_hello(live_server, session) -> None:
    async def scenario() -> None:
        operator = await OperatorSocket.open(live_server.ws_url, session["id"])
        await operator.send_raw(json.dumps({"type": "ping", "seq": 1, "t": 0.0}))
        code, messages = await operator.closed()
        assert code == CloseCode.AUTH_FAILED
        assert messages[0].code == "expected_hello" and messages[0].ref_seq == 1

    run(scenario())


def test_unsupported_protocol_version_is_refused(live_server, session) -> None:
    async def scenario() -> None:
        operator = await OperatorSocket.open(live_server.ws_url, session["id"])
        await operator.send_raw(encode(Hello(v=99, seq=0, t=0.0, session_id=session["id"],
                                             token=session["operator_token"])))
        code, messages = await operator.closed()
        assert code == CloseCode.UNSUPPORTED_VERSION
        assert messages[0].code == "unsupported_version" and "1" in messages[0].message

    run(scenario())


def test_unknown_session_closes_with_session_not_found(live_server) -> None:
    async def scenario() -> None:
        operator = await OperatorSocket.open(live_server.ws_url, "no-such-session")
        code, messages = await operator.closed()
        assert code == CloseCode.SESSION_NOT_FOUND
        assert messages[0].code == "session_not_found"

    run(scenario())


# --------------------------------------------------------------------------- bad input


def test_malformed_unknown_and_invalid_messages_get_errors_and_the_socket_lives(
        live_server, session) -> None:
    async def scenario() -> None:
        operator = await join(live_server, session)
        bad = [
            ("{not json", "malformed"),
            (json.dumps({"type": "teleport", "seq": 1, "t": 0}), "unknown_type"),
            (json.dumps({"type": "controller", "seq": 7, "t": 0, "pose": {"p": [0, 0]}}),
             "invalid"),
            (b"\x00\x01garbage", "malformed"),
        ]
        for data, _ in bad:
            await operator.send_raw(data)
        errors = [await operator.wait_for(lambda m: m.type == "error") for _ in bad]
        assert [e.code for e in errors] == [code for _, code in bad]
        assert errors[2].ref_seq == 7 and not any(e.fatal for e in errors)
        seq = await operator.ping()
        pong = await operator.wait_for(lambda m: m.type == "pong")
        assert pong.echo_seq == seq
        await operator.close()

    run(scenario())


def test_too_many_invalid_messages_in_a_row_close_with_protocol_error(live_server, session
                                                                       ) -> None:
    async def scenario() -> None:
        operator = await join(live_server, session)
        for _ in range(5):  # the test server's malformed_before_close
            await operator.send_raw("][")
        code, messages = await operator.closed()
        assert code == CloseCode.PROTOCOL_ERROR
        assert messages[-1].type == "error" and messages[-1].fatal

    run(scenario())


def test_out_of_order_seq_is_reported_and_not_applied(live_server, session) -> None:
    async def scenario() -> None:
        operator = await join(live_server, session)
        operator.seq = 10
        await operator.ping()  # seq 11
        await operator.wait_for(lambda m: m.type == "pong")
        operator.seq = 4
        stale = await operator.ping()  # seq 5 < 11
        error = await operator.wait_for(lambda m: m.type in ("error", "pong"))
        assert error.type == "error" and error.code == "out_of_order" and error.ref_seq == stale
        await operator.close()

    run(scenario())


def test_oversized_message_closes_with_message_too_big(live_server, session) -> None:
    async def scenario() -> None:
        operator = await join(live_server, session)
        await operator.send_raw(json.dumps({"type": "ping", "seq": 1, "t": 0,
                                            "pad": "x" * 70_000}))
        code, messages = await operator.closed()
        assert code == CloseCode.MESSAGE_TOO_BIG
        assert messages[-1].code == "too_large"

    run(scenario())


def test_flooding_is_dropped_then_closed_and_the_loop_keeps_its_rate(live_server, session
                                                                      ) -> None:
    async def scenario() -> None:
        watcher = await join(live_server, session)
        await watcher.intent("reset")  # a fresh episode: its step counter runs all along
        await watcher.wait_for(lambda m: m.type == "event" and m.kind == "episode_start")
        before = (await watcher.state()).step
        sent = 0
        flood = await join(live_server, session)  # takes the seat; the watcher is superseded
        arrivals: list[tuple[float, object]] = []

        async def read_all() -> int | None:
            # Read while flooding (an unread client stops reading its socket, close frame
            # included), noting when each message arrived.
            with contextlib.suppress(websockets.ConnectionClosed):
                while True:
                    message = await flood.next_message(timeout=30)
                    arrivals.append((time.monotonic(), message))
            return flood.ws.close_code

        reader = asyncio.create_task(read_all())
        flood_started = time.monotonic()
        with contextlib.suppress(websockets.ConnectionClosed):
            while time.monotonic() - flood_started < 10 and not reader.done():
                for _ in range(200):
                    await flood.ping()
                    sent += 1
                await asyncio.sleep(0.01)
        code = await reader
        assert code == CloseCode.POLICY_VIOLATION
        limited = [(at, m) for at, m in arrivals if m.type == "error" and m.code == "rate_limited"]
        assert limited and limited[-1][1].fatal and not any(m.fatal for _, m in limited[:-1])
        # docs/protocol.md: one error a second from the first drop, the close after
        # rate_violations_before_close (2 on this server) seconds of it. Arrival times carry
        # the sender's jitter (2 busy cores), hence the slack; test_ratelimit.py is exact.
        first = limited[0][0]
        warned = [at - first for at, _ in limited[:-1]]
        assert all(b - a > 0.7 for a, b in itertools.pairwise(warned)), warned
        assert 1.7 < limited[-1][0] - first < 5.0, limited[-1][0] - first
        pongs = sum(1 for _, m in arrivals if m.type == "pong")
        assert pongs < sent  # the excess was dropped, not queued
        # The session's loop was not stalled: steps went on at (about) the control rate.
        again = await join(live_server, session)
        after = (await again.state()).step
        elapsed = time.monotonic() - flood_started
        # The flood is the server process's to absorb; the worker's 20 Hz loop must not feel
        # it. 0.75: the slack the busy 2-core box needs (joins, CI neighbours), while a loop
        # slowed by a quarter is no longer real time and fails.
        assert after - before >= 0.75 * 20 * elapsed, (after - before, elapsed)
        await again.close()
        await watcher.close()

    run(scenario())


# --------------------------------------------------------------------------- liveness


def test_ping_is_answered_with_pong_echoing_seq_and_t(live_server, session) -> None:
    async def scenario() -> None:
        operator = await join(live_server, session)
        seq = await operator.ping()
        pong = await operator.wait_for(lambda m: m.type == "pong")
        assert pong.echo_seq == seq and pong.echo_t > 0
        await operator.close()

    run(scenario())


def test_resume_within_grace_supersedes_the_old_connection(live_server, session) -> None:
    async def scenario() -> None:
        first = await join(live_server, session)
        token = first.welcome.resume_token
        second = await OperatorSocket.join(live_server.ws_url, session["id"], None,
                                           resume_token=token)
        assert second.welcome.resumed is True
        assert second.welcome.resume_token != token  # rotated on every welcome
        code, _ = await first.closed()
        assert code == CloseCode.SUPERSEDED
        await second.close()
        # Dropped: the new resume token still works within the grace period ...
        third = await OperatorSocket.join(live_server.ws_url, session["id"], None,
                                          resume_token=second.welcome.resume_token)
        assert third.welcome.resumed is True
        stale = third.welcome.resume_token
        await third.close()
        # ... and not after it (the test server's grace is 3 s).
        await asyncio.sleep(3.5)
        late = await OperatorSocket.open(live_server.ws_url, session["id"])
        await late.send_raw(encode(Hello(v=1, seq=0, t=0.0, session_id=session["id"],
                                         resume_token=stale)))
        code, _ = await late.closed()
        assert code == CloseCode.AUTH_FAILED

    run(scenario())


def test_stale_input_holds_the_robot_still(live_server, session) -> None:
    async def scenario() -> None:
        operator = await join(live_server, session)
        await operator.intent("reset")  # a fresh episode, the arm at rest
        await operator.wait_for(lambda m: m.type == "event" and m.kind == "episode_start")
        # Drive: grip held, the controller moves up 6 cm (y_up tracking frame -> base +z).
        for i in range(30):
            await operator.controller([0.0, 0.002 * i, 0.0], grip=1.0)
            await asyncio.sleep(0.03)
        driving = await operator.wait_for(
            lambda m: m.type == "state" and m.echo_seq == operator.seq)
        assert driving.control.source == "human"
        assert driving.echo_seq is not None and driving.timing.latency_ms is not None
        # Stop sending: after stale_input_ms the arbiter holds and the EE stays where it is.
        held = await operator.wait_for(lambda m: m.type == "state" and m.control.source == "hold",
                                       timeout=5)
        assert held.control.trigger == "failure:stale_input" and held.clutch is False
        for _ in range(5):  # let the joint controller settle on the last command
            await operator.state()
        later = [await operator.state() for _ in range(10)]
        assert later[-1].step > held.step  # physics goes on ...
        ee = np.array([s.ee_pose.p for s in later])
        assert np.abs(ee - ee[0]).max() < 2e-3  # ... the robot does not move
        await operator.close()

    run(scenario())


def test_binary_encoding_both_ways(live_server, session) -> None:
    async def scenario() -> None:
        operator = await join(live_server, session, binary=True)
        raw = await asyncio.wait_for(operator.ws.recv(), 10)
        assert isinstance(raw, bytes) and raw[:1] == b"T"  # every frame, events included
        keypoints = synthetic_hand(0.5).tolist()
        seq = operator.next_seq()
        await operator.send(HandInput(seq=seq, t=time.time(), wrist=Pose(p=[0, 0, 0]),
                                      keypoints=keypoints))
        state = await operator.wait_for(lambda m: m.type == "state" and m.echo_seq == seq)
        assert state.control.source == "human"
        await operator.close()

    run(scenario())


def test_intents_end_episodes_and_unavailable_ones_are_refused(live_server, session) -> None:
    async def scenario() -> None:
        operator = await join(live_server, session)
        await operator.intent("reset")
        start = await operator.wait_for(lambda m: m.type == "event" and m.kind == "episode_start")
        seq = await operator.intent("request_grasp")
        refused = await operator.wait_for(lambda m: m.type == "error")
        assert refused.code == "not_available" and refused.ref_seq == seq
        await operator.intent("mark_failure")
        end = await operator.wait_for(lambda m: m.type == "event" and m.kind == "episode_end")
        assert end.episode == start.episode
        assert end.data["outcome"] == "failed" and end.data["reason"] == "operator_mark"
        await operator.intent("mark_success")
        error = await operator.wait_for(lambda m: m.type == "error")
        assert error.code == "no_episode"
        await operator.close()
        with api_client(live_server) as client:
            detail = client.get(f"/api/v1/sessions/{session['id']}").json()
        marked = next(e for e in detail["episodes"] if e["index"] == start.episode)
        assert (marked["status"], marked["reason"]) == ("failed", "operator_mark")

    run(scenario())


def test_a_reset_after_the_operator_left_outlives_their_grace_period(live_server, session
                                                                     ) -> None:
    """The grace period abandons the episode its operator left; a reset ended that one, so the
    fresh episode must still be running when the grace runs out (an operator joining a few
    seconds after an admin's reset would otherwise find it aborted ``operator_lost``)."""
    async def scenario() -> None:
        operator = await join(live_server, session)
        await operator.close()  # the grace period starts (3 s on the test server)

    run(scenario())
    with api_client(live_server) as api:
        api.post(f"/api/v1/sessions/{session['id']}/reset", json={}).raise_for_status()
        fresh = api.get(f"/api/v1/sessions/{session['id']}").json()["episode"]
        time.sleep(4.0)
        detail = api.get(f"/api/v1/sessions/{session['id']}").json()
    episode = next(e for e in detail["episodes"] if e["index"] == fresh)
    assert episode["status"] == "running", episode
    assert detail["episode"] == fresh


def test_the_episode_an_operator_left_is_abandoned_when_their_grace_ends(live_server, session
                                                                        ) -> None:
    with api_client(live_server) as api:
        api.post(f"/api/v1/sessions/{session['id']}/reset", json={}).raise_for_status()
        left = api.get(f"/api/v1/sessions/{session['id']}").json()["episode"]

        async def scenario() -> None:
            operator = await join(live_server, session)
            await operator.close()  # the grace period starts (3 s on the test server)

        run(scenario())
        time.sleep(4.0)
        detail = api.get(f"/api/v1/sessions/{session['id']}").json()
    episode = next(e for e in detail["episodes"] if e["index"] == left)
    assert (episode["status"], episode["reason"]) == ("aborted", "operator_lost"), episode
