"""Running sessions follow their task's promoted policy version, from their next episode.

An asyncio task of `tandem serve`: every `RetrainSettings.poll_s` it resolves the task policy
of each live autonomy session (`PolicyResolver.resolve`, in a thread: database, object store,
a readability check) and, when the promoted version is not the one the session was last given,
sends its worker a `PolicyUpdate`. The worker loads it beside its loop and swaps it in at its
next episode's start (`server.worker.autonomy.reload`), so an episode runs one version from
start to end and its events and steps say which. A version that cannot be resolved (missing
from the store, unreadable) changes nothing for a session already running: it keeps its policy
and the failure is logged (new sessions are refused with it, as before).
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging

from server.arbiter import TASK_POLICY_MODES
from server.policies.resolver import PolicyResolver
from server.sessions.manager import SessionManager
from server.worker.assist.loading import PolicyUnavailable
from server.worker.autonomy.loading import task_kind
from server.worker.messages import PolicyUpdate

log = logging.getLogger(__name__)


async def refresh_once(manager: SessionManager, resolver: PolicyResolver) -> int:
    """One pass; how many sessions were sent a new version."""
    sent = 0
    for session_id in manager.known_ids:
        session = manager.find(session_id)
        if session is None or not session.live or session.mode not in TASK_POLICY_MODES:
            continue
        current = session.policies.task
        if current is None:
            continue
        try:
            resolved = await asyncio.to_thread(resolver.resolve, task_kind(session.task),
                                               session.mode, robot=session.robot)
        except PolicyUnavailable as exc:
            log.warning("session %s keeps %s: %s", session.id, current.label, exc)
            continue
        if resolved is None or resolved.label == current.label:
            continue
        if session.worker.send(PolicyUpdate("task", str(resolved.path), resolved.label)):
            session.policies = dataclasses.replace(session.policies, task=resolved)
            log.info("session %s: %s from its next episode (was %s)", session.id,
                     resolved.label, current.label)
            sent += 1
    return sent


async def follow_promotions(manager: SessionManager, resolver: PolicyResolver,
                            interval_s: float) -> None:
    while True:
        await asyncio.sleep(interval_s)
        try:
            await refresh_once(manager, resolver)
        except Exception:  # a failed pass (database away) must not end the task
            log.exception("policy refresh failed")
