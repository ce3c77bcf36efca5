"""``/api/v1/sessions``: create, list, detail, start, pause, reset, rewind, end."""

from __future__ import annotations

import asyncio
import logging
import uuid
from datetime import datetime
from typing import Annotated

from fastapi import APIRouter, Body, Depends, HTTPException, Query, Request, status

from protocol.vocabulary import SessionStatus
from server.api.deps import DatabaseDep, ManagerDep, PoliciesDep
from server.api.errors import error_responses, invalid
from server.api.params import (
    CreatedAfter,
    CreatedBefore,
    ModeName,
    Offset,
    OperatorFilter,
    RobotName,
    SessionId,
    TaskName,
    matching,
)
from server.api.routes.episodes import CURSOR_PATTERN
from server.api.schemas import (
    EpisodeOut,
    ResetRequest,
    RewindRequest,
    SessionCreate,
    SessionCreated,
    SessionDetail,
    SessionOut,
    SessionPage,
    WorkerOut,
)
from server.arbiter import ASSISTED_MODES, HAND_POLICY_MODES, TASK_POLICY_MODES
from server.auth.dependencies import AnyRole, Driver
from server.auth.principal import Principal
from server.cluster.identity import public_url, websocket_base
from server.errors import InvalidSessionState, SessionNotFound
from server.policies.resolver import SessionPolicies
from server.sessions.history import AnySession, PastEpisode, PastSession, SessionHistory, browse
from server.sessions.manager import SessionQuery
from server.sessions.session import LiveSession
from server.task_objects import InvalidObjectChoice, object_reset_options
from server.worker.rewind import RewindRefused
from storage.db import Database, decode_cursor, set_session_creator
from storage.db.cursor import encode_cursor
from storage.errors import InvalidValueError, StorageError

log = logging.getLogger(__name__)
router = APIRouter(prefix="/sessions", tags=["sessions"])
SESSION_ORDER = "-created_at"  # the list's one order: newest first, ties by id

NOT_FOUND = (404, "No session with this id (that this key may see: an operator key sees the "
                  "sessions of the operator of its name only).")
NOT_LIVE = (409, ("The session is not live in this server (an earlier run's), or its state "
                  "does not allow this (e.g. pause before start, anything after end), or its "
                  "worker failed."))
NO_CAPACITY = (503, ("As many live sessions run as the server allows (TANDEM_MAX_LIVE_SESSIONS), "
                     "or an assisted mode's policy checkpoint is missing or unreadable."))


def operator_path(session_id: str) -> str:
    return f"/api/v1/sessions/{session_id}/operator"


def session_out(session: LiveSession) -> SessionOut:
    current = session.current_episode
    return SessionOut(
        id=session.id, task=session.task, robot=session.robot, mode=session.mode,
        operator=session.operator, seed=session.seed, status=session.status,
        failure=session.failure, created_at=session.created_at, ended_at=session.ended_at,
        control_hz=session.control_hz, operator_connected=session.seat.connection is not None,
        episode=current.index if current is not None else None,
        episodes_count=len(session.episodes),
    )


def past_session_out(session: PastSession) -> SessionOut:
    return SessionOut(
        id=session.id, task=session.task, robot=session.robot, mode=session.mode,
        operator=session.operator, seed=session.seed, status=session.status,
        failure=session.failure, created_at=session.created_at, ended_at=session.ended_at,
        control_hz=session.control_hz, operator_connected=False, episode=session.last_episode,
        episodes_count=session.episodes_count,
    )


def any_session_out(session: AnySession) -> SessionOut:
    if isinstance(session, LiveSession):
        return session_out(session)
    return past_session_out(session)


def past_session_detail(session: PastSession, episodes: list[PastEpisode]) -> SessionDetail:
    return SessionDetail(**past_session_out(session).model_dump(),
                         episodes=[EpisodeOut(**vars(e)) for e in episodes], worker=None)


def _not_found(session_id: str) -> SessionNotFound:
    return SessionNotFound(f"no session {session_id!r}")


async def live_session(principal: Driver, session_id: SessionId, manager: ManagerDep,
                       database: DatabaseDep) -> LiveSession:
    """The session this server runs, if the key may drive it; 409 for one of an earlier run,
    404 for an unknown id or someone else's (as an operator key sees it)."""
    session = manager.find(session_id)
    if session is not None:
        if not principal.owns(session.operator):
            raise _not_found(session_id)
        return session
    past = await asyncio.to_thread(SessionHistory(database).find, session_id)
    if past is None or not principal.owns(past.operator):
        raise _not_found(session_id)
    raise InvalidSessionState(f"session {session_id} is not live in this server: it is "
                              f"{past.status.value}, from an earlier server run")


LiveSessionDep = Annotated[LiveSession, Depends(live_session)]


def session_detail(session: LiveSession) -> SessionDetail:
    worker = session.worker
    report = session.loop_report
    return SessionDetail(
        **session_out(session).model_dump(),
        episodes=[EpisodeOut(**vars(e)) for e in session.episodes],
        worker=WorkerOut(
            pid=worker.pid, alive=worker.alive, exit_code=worker.exit_code,
            startup_s=session.startup_s, loop=vars(report) if report is not None else None,
        ),
    )


def _record_creator(database: Database, session_id: str, principal: Principal) -> None:
    try:
        with database.transaction() as tx:
            set_session_creator(tx, session_id, principal.key_id)
    except StorageError as exc:  # the session runs anyway; only the record is missing
        log.warning("session %s: its creator (key %s) was not recorded: %s", session_id,
                    principal.key_id, exc)


@router.post("", status_code=status.HTTP_201_CREATED, response_model=SessionCreated,
             responses=error_responses(400, 422, NO_CAPACITY))
async def create_session(principal: Driver, body: SessionCreate, manager: ManagerDep,
                         resolver: PoliciesDep, database: DatabaseDep, request: Request
                         ) -> SessionCreated:
    """Create a session and spawn its worker; returns the operator join token (once).

    An operator key creates sessions of its own operator (``operator`` defaults to its name and
    may be no other: 403); an admin key names any operator, or none. An assisted mode runs the
    promoted version of each policy it needs (the shipped checkpoint when none is
    promoted); if that version's checkpoint is missing or unreadable the session is refused
    (503, naming the version) before a worker starts. So does copilot's learned hand policy (a
    hand checkpoint for another robot is refused too); its ``hand_policy`` may choose the force
    controller instead, which needs none. So does autonomy's task policy (the promoted
    ``task_<task>`` version, else the shipped ``policies/checkpoints/task_<task>.pt``): a missing
    one, or one trained for another task or robot, is a 503 naming the file and
    ``tandem train policy --task ...``."""
    if not principal.sees_everything:
        if body.operator not in (None, principal.name):
            raise HTTPException(403, f"an operator key creates sessions of its own operator "
                                     f"({principal.name!r}), not of {body.operator!r}")
        body = body.model_copy(update={"operator": principal.name})
    policies = SessionPolicies()
    if body.mode in (*ASSISTED_MODES, *HAND_POLICY_MODES, *TASK_POLICY_MODES):  # DB, store
        policies = await asyncio.to_thread(resolver.for_mode, body.mode, robot=body.robot,
                                           hand_policy=body.session_hand_policy, task=body.task)
    session = await manager.create(body, policies)
    await asyncio.to_thread(_record_creator, database, session.id, principal)
    settings = request.app.state.settings
    return SessionCreated(**session_out(session).model_dump(),
                          operator_token=session.operator_token,
                          operator_url=operator_path(session.id),
                          websocket_url=websocket_base(public_url(settings))
                          + operator_path(session.id),
                          server_id=request.app.state.server_id)


@router.get("", response_model=SessionPage, responses=error_responses(422))
async def list_sessions(
    principal: AnyRole,
    manager: ManagerDep,
    database: DatabaseDep,
    status_: Annotated[SessionStatus | None, Query(alias="status")] = None,
    task: TaskName | None = None,
    robot: RobotName | None = None,
    mode: ModeName | None = None,
    operator: OperatorFilter = None,
    created_after: CreatedAfter = None,
    created_before: CreatedBefore = None,
    limit: Annotated[int, Query(ge=1, le=500, description="At most this many.")] = 50,
    offset: Offset = 0,
    cursor: Annotated[str | None, Query(
        min_length=1, max_length=512, json_schema_extra={"pattern": CURSOR_PATTERN},
        description="The `next_cursor` of the previous page: this page starts after it."
    ), matching(CURSOR_PATTERN, "a next_cursor as a page gave it")] = None,
) -> SessionPage:
    """Every indexed session, this run's and earlier runs', newest first, filtered (AND) and
    paginated. This run's sessions show their live state (operator seat, current episode,
    ``starting``/``ready``); earlier runs' show what the index holds (``ended``, ``failed``,
    ``interrupted`` for those a server stopped while they were live). An operator key lists
    the sessions of its own operator only."""
    if created_after is not None and created_before is not None \
            and created_after >= created_before:
        raise invalid(["query", "created_before"],
                      f"created_before ({created_before.isoformat()}) must be after "
                      f"created_after ({created_after.isoformat()})")
    position = None
    if cursor is not None:
        try:
            made = decode_cursor(cursor, SESSION_ORDER)
        except InvalidValueError as exc:
            raise invalid(["query", "cursor"], str(exc)) from None
        if not isinstance(made.value, datetime):
            raise invalid(["query", "cursor"], "cursor is not a sessions cursor")
        position = (made.value, str(made.id))
    if not principal.may_list(operator):
        return SessionPage(items=[], total=0, limit=limit, offset=offset)
    query = SessionQuery(status=status_, task=task, robot=robot, mode=mode,
                         operator=principal.listing_operator(operator),
                         created_after=created_after, created_before=created_before,
                         after=position, limit=limit, offset=offset)
    live, known = manager.matching(query), manager.known_ids  # read together, on the loop
    items, total = await asyncio.to_thread(browse, live, SessionHistory(database), query, known)
    last = items[-1] if len(items) == limit else None
    following = encode_cursor(SESSION_ORDER, last.created_at, uuid.UUID(last.id)) \
        if last is not None else None
    return SessionPage(items=[any_session_out(s) for s in items], total=total, limit=limit,
                       offset=offset, next_cursor=following)


@router.get("/{session_id}", response_model=SessionDetail,
            responses=error_responses(NOT_FOUND, 422))
async def get_session(principal: AnyRole, session_id: SessionId, manager: ManagerDep,
                      database: DatabaseDep) -> SessionDetail:
    """Detail of a session of this run (with its worker), or of an earlier run (from the
    index, ``worker: null``)."""
    session = manager.find(session_id)
    if session is not None:
        if not principal.owns(session.operator):
            raise _not_found(session_id)
        return session_detail(session)
    history = SessionHistory(database)

    def load() -> tuple[PastSession | None, list[PastEpisode]]:
        past = history.find(session_id)
        return past, history.episodes(session_id) if past is not None else []

    past, episodes = await asyncio.to_thread(load)
    if past is None or not principal.owns(past.operator):
        raise _not_found(session_id)
    return past_session_detail(past, episodes)


@router.post("/{session_id}/start", response_model=SessionDetail,
             responses=error_responses(NOT_FOUND, NOT_LIVE, 422,
                                       (504, "The worker did not come up in time.")))
async def start_session(session: LiveSessionDep, manager: ManagerDep) -> SessionDetail:
    """Start (waiting for the worker to be ready) or resume a paused session."""
    return session_detail(await manager.start(session.id))


@router.post("/{session_id}/pause", response_model=SessionDetail,
             responses=error_responses(NOT_FOUND, NOT_LIVE, 422))
async def pause_session(session: LiveSessionDep, manager: ManagerDep) -> SessionDetail:
    """Freeze the simulation; the robot is held and nothing is recorded until start."""
    return session_detail(await manager.pause(session.id))


@router.post("/{session_id}/reset", response_model=SessionDetail,
             responses=error_responses(400, NOT_FOUND, NOT_LIVE, 422))
async def reset_session(
    session: LiveSessionDep, manager: ManagerDep,
    body: Annotated[ResetRequest | None, Body()] = None,
) -> SessionDetail:
    """End the current episode (outcome ``aborted`` unless it already ended) and start the next,
    optionally with a chosen seed, target object and/or object split (422 lists the objects the
    session's task can take)."""
    body = body or ResetRequest()
    try:
        options = object_reset_options(session.task, body.object, body.object_split)
    except InvalidObjectChoice as exc:
        field = "object" if body.object is not None else "object_split"
        raise invalid(["body", field], str(exc)) from None
    return session_detail(await manager.reset(session.id, body.seed, options))


@router.post("/{session_id}/rewind", response_model=SessionDetail,
             responses=error_responses(400, NOT_FOUND, NOT_LIVE, 422))
async def rewind_session(session: LiveSessionDep, manager: ManagerDep, body: RewindRequest
                         ) -> SessionDetail:
    """Go `seconds` back in the current episode, restored from its recorded environment state,
    and record again from there: the episode ends ``rewound`` (kept, linked, left out of
    training by default) and a new episode, whose ``rewound_from`` names it and the step,
    continues in the operator's hands. A moment the session does not hold (before the
    episode's start, beyond the buffer, another episode) is a 422 naming the valid range."""
    try:
        return session_detail(await manager.rewind(session.id, body.seconds, body.episode))
    except RewindRefused as exc:
        raise invalid(["body", exc.field], str(exc)) from None


@router.post("/{session_id}/end", response_model=SessionDetail,
             responses=error_responses(NOT_FOUND, NOT_LIVE, 422))
async def end_session(session: LiveSessionDep, manager: ManagerDep) -> SessionDetail:
    """End the session: the episode in progress ends ``aborted``, the worker stops."""
    return session_detail(await manager.end(session.id))
