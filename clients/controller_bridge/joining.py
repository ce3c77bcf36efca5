"""Join a session (``--session ID --token T``) or create one over REST (``--task``), for every
bridge's command line."""

from __future__ import annotations

import argparse
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass

from clients.session import ClientOptions, SessionClient, SessionsApi, session_credentials
from clients.session.errors import ClientError
from protocol import SessionStatus


def add_session_arguments(parser: argparse.ArgumentParser, client_name: str) -> None:
    group = parser.add_argument_group("session")
    group.add_argument("--server", default="http://127.0.0.1:8000", help="server base URL")
    group.add_argument("--api-key", default=None,
                       help="API key for the server's REST calls (default: TANDEM_API_KEY)")
    group.add_argument("--session", default=None, help="join this session (needs --token)")
    group.add_argument("--token", default=None, help="operator token of --session")
    group.add_argument("--task", default="pick_place",
                       help="task of the session to create when --session is not given")
    group.add_argument("--robot", default=None, help="robot of a created session")
    group.add_argument("--operator", default=None,
                       help="operator name: recorded with the session, keys the calibration")
    group.add_argument("--binary", action="store_true", help="use the compact binary encoding")
    group.add_argument("--keep-session", action="store_true",
                       help="do not end a session this command created")
    parser.set_defaults(client_name=client_name)


@dataclass(frozen=True)
class JoinedSession:
    client: SessionClient
    session_id: str
    created: bool


@asynccontextmanager
async def joined_session(args: argparse.Namespace) -> AsyncIterator[JoinedSession]:
    """A connected client on the session the arguments name (created and started if needed);
    a created session is ended on exit unless ``--keep-session``."""
    if (args.session is None) != (args.token is None):
        raise ClientError("--session and --token go together")
    async with SessionsApi(args.server, api_key=args.api_key) as api:
        created = args.session is None
        if created:
            answer = await api.create_session(task=args.task, robot=args.robot,
                                              operator=args.operator)
            session_id, token = session_credentials(answer)
            await api.wait_until(session_id, (SessionStatus.READY, SessionStatus.RUNNING))
            await api.start(session_id)
        else:
            session_id, token = args.session, args.token
        options = ClientOptions(binary=args.binary, client_name=args.client_name)
        client = SessionClient(args.server, session_id, token, options)
        try:
            await client.connect()
            yield JoinedSession(client, session_id, created)
        finally:
            await client.close()
            if created and not args.keep_session:
                await api.end(session_id)
