"""SessionClient through real sockets against a real `tandem serve` and its simulator."""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from urllib.parse import urlsplit

import httpx
import pytest

from clients.session import (
    AuthRejected,
    ClientOptions,
    ConnectionLost,
    InvalidInput,
    SessionClient,
)
from clients.session.credentials import auth_headers
from protocol import CloseCode, IntentKind, State
from tests.clients.tcp_proxy import CuttableProxy

POSE = ((0.1, 1.0, -0.3), (1.0, 0.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def live_session(tandem_server: str) -> Iterator[tuple[str, str, str]]:
    """(server URL, session id, operator token) of a started teleop session."""
    api = httpx.Client(base_url=f"{tandem_server}/api/v1", timeout=120.0, trust_env=False,
                       headers=auth_headers(None))
    created = api.post("/sessions", json={"task": "pick_place", "seed": 3,
                                          "operator": "client-tests"})
    assert created.status_code == 201, created.text
    body = created.json()
    started = api.post(f"/sessions/{body['id']}/start")
    assert started.status_code == 200, started.text
    yield tandem_server, body["id"], body["operator_token"]
    api.post(f"/sessions/{body['id']}/end")
    api.close()


def _run(coro):  # one event loop per test: no plugin needed
    return asyncio.run(asyncio.wait_for(coro, timeout=90))


@pytest.mark.parametrize("auth", ["header", "hello"])
def test_connect_with_either_auth_and_receive_state(live_session, auth: str) -> None:
    url, session_id, token = live_session

    async def scenario() -> None:
        async with SessionClient(url, session_id, token, ClientOptions(auth=auth)) as client:
            welcome = client.welcome
            assert welcome.session_id == session_id and welcome.task == "pick_place"
            assert len(welcome.alignment.rotation) == 9 and welcome.resume_token
            state = await client.next_state(timeout=10)
            assert isinstance(state, State)
            assert len(state.qpos) > 0 and state.objects
            newer = await client.next_state(timeout=10)
            assert newer is not state
            rtt = await client.ping()
            assert 0.0 < rtt < 5.0 and len(client.stats.ping_rtt) == 1

    _run(scenario())


def test_wrong_token_is_rejected(live_session) -> None:
    url, session_id, _ = live_session

    async def scenario() -> None:
        for auth in ("header", "hello"):
            client = SessionClient(url, session_id, "not-the-token", ClientOptions(auth=auth))
            with pytest.raises(AuthRejected):
                await client.connect()
        unknown = SessionClient(url, "no-such-session", "x")
        with pytest.raises(AuthRejected):
            await unknown.connect()

    _run(scenario())


@pytest.mark.parametrize("binary", [False, True])
def test_codec_choice_is_honoured_both_ways(live_session, binary: bool) -> None:
    url, session_id, token = live_session

    async def scenario() -> None:
        async with SessionClient(url, session_id, token, ClientOptions(binary=binary)) as client:
            await client.send_device("controller", rate_hz=30.0)
            seqs = []
            for _ in range(15):
                seq = await client.send_controller(POSE, trigger=0.0, grip=0.0)
                seqs.append(seq)
                await asyncio.sleep(1 / 30)
            state = await client.next_state(timeout=10)
            # The server applied our controller input (sent in our codec) and says which.
            for _ in range(20):
                if state.echo_seq in seqs:
                    break
                state = await client.next_state(timeout=10)
            assert state.echo_seq in seqs
            assert len(client.stats.input_rtt) >= 1
            states = client.stats.states
            assert states >= 1
            if binary:
                assert client.stats.binary_frames >= states  # state frames come binary
            else:
                assert client.stats.binary_frames == 0 and client.stats.text_frames > states

    _run(scenario())


def test_invalid_input_is_refused_before_sending(live_session) -> None:
    url, session_id, token = live_session

    async def scenario() -> None:
        async with SessionClient(url, session_id, token) as client:
            sent = client.stats.sent
            with pytest.raises(InvalidInput):
                await client.send_controller(POSE, trigger=1.5)
            with pytest.raises(InvalidInput):
                await client.send_hand(POSE, [[0.0, 0.0, 0.0]] * 20)
            with pytest.raises(InvalidInput):
                await client.send_intent("fly_away")
            with pytest.raises(InvalidInput):
                await client.send_controller(((0.0, 0.0), (1.0, 0.0, 0.0, 0.0)))
            assert client.stats.sent == sent
            assert client.errors == []  # nothing malformed reached the server

    _run(scenario())


def test_resume_after_a_dropped_connection(live_session) -> None:
    url, session_id, token = live_session
    target = urlsplit(url)

    async def scenario() -> None:
        proxy = CuttableProxy(target.hostname or "127.0.0.1", target.port or 80)
        await proxy.start()
        client = SessionClient(proxy.url, session_id, token, ClientOptions(binary=True))
        try:
            first = await client.connect()
            assert first.resumed is False
            await client.next_state(timeout=10)
            assert proxy.cut() >= 2  # both directions of the one WebSocket
            # Stream inputs while it reconnects: they are dropped, not queued (latest wins).
            while client.stats.resumes == 0:
                await client.send_controller(POSE)
                await asyncio.sleep(0.02)
            assert client.connected and client.welcome.resumed is True
            assert client.welcome.session_id == session_id
            assert proxy.connections == 2
            before = client.stats.states
            await client.next_state(timeout=10)
            assert client.stats.states > before
            # Intents wait for the connection rather than vanish; this one is harmless.
            await client.send_intent(IntentKind.CLUTCH_RELEASE)
            assert await client.ping() > 0
        finally:
            await client.close()
            await proxy.close()

    _run(scenario())


def test_superseded_connection_is_lost_for_good(live_session) -> None:
    url, session_id, token = live_session

    async def scenario() -> None:
        first = SessionClient(url, session_id, token)
        await first.connect()
        second = SessionClient(url, session_id, token)
        await second.connect()  # a new operator connection takes the seat
        with pytest.raises(ConnectionLost) as lost:
            for _ in range(100):
                await first.next_state(timeout=5)
        assert lost.value.close_code == CloseCode.SUPERSEDED
        assert first.closed and first.stats.resumes == 0  # no fight over the seat
        await second.next_state(timeout=10)
        await first.close()
        await second.close()

    _run(scenario())


async def _swallows_one_cancellation() -> None:
    """A reader caught where `asyncio.wait_for` (Python 3.11) can drop a cancel: it runs on."""
    try:
        await asyncio.sleep(60)
    except asyncio.CancelledError:
        pass
    await asyncio.sleep(60)


async def _connected_with_a_stubborn_reader(url: str, session_id: str, token: str) -> SessionClient:
    client = SessionClient(url, session_id, token)
    await client.connect()
    client._reader.cancel()  # the real reader goes; one that swallows a cancel takes its place
    client._reader = asyncio.ensure_future(_swallows_one_cancellation())
    await asyncio.sleep(0)
    return client


def test_close_stops_a_reader_that_swallows_a_cancellation(live_session) -> None:
    url, session_id, token = live_session

    async def scenario() -> None:
        client = await _connected_with_a_stubborn_reader(url, session_id, token)
        reader = client._reader
        closing = asyncio.ensure_future(client.close())
        done, _ = await asyncio.wait({closing}, timeout=5)  # unlike wait_for, never cancels it
        if not done:  # one cancel only: close() waits out the reader's 60 s
            closing.cancel()
            pytest.fail("close() did not stop a reader that swallowed a cancellation")
        assert reader.done() and client.closed

    _run(scenario())


def test_a_cancelled_close_still_closes_the_client(live_session) -> None:
    url, session_id, token = live_session

    async def scenario() -> None:
        client = await _connected_with_a_stubborn_reader(url, session_id, token)
        closing = asyncio.ensure_future(client.close())
        await asyncio.sleep(0.1)  # close() is now waiting for the reader
        closing.cancel()
        with pytest.raises(asyncio.CancelledError):
            await closing  # the caller's cancellation is not swallowed
        assert client.closed
        with pytest.raises(ConnectionLost):
            await client.next_state(timeout=1)

    _run(scenario())


def test_concurrent_senders_never_put_seq_out_of_order(live_session) -> None:
    url, session_id, token = live_session

    async def scenario() -> None:
        async with SessionClient(url, session_id, token, ClientOptions(binary=True)) as client:
            # Paced below the server's rate limit (Limits.max_messages_per_s) on purpose.
            async def stream() -> None:
                for _ in range(60):
                    await client.send_controller(POSE)
                    await asyncio.sleep(0.02)

            async def pings() -> None:
                for _ in range(10):
                    await client.ping()

            async def intents() -> None:
                for _ in range(10):
                    await client.send_intent(IntentKind.CLUTCH_RELEASE)
                    await asyncio.sleep(0.05)

            await asyncio.gather(stream(), stream(), pings(), intents())
            await client.ping()  # every earlier message has been read by the server
            assert [e.code for e in client.errors] == []

    _run(scenario())
