"""One episode from the operator's side: wait for it to start, do the task, wait for its end.

The server decides when an episode ends (task success or failure, its time limit, an operator
intent) and says so with an ``episode_end`` event carrying the outcome; the operator never
judges success itself. If the plan finishes and no end comes, the operator looks again and
retries the task (the object may have bounced out of the box) until its patience runs out, then
marks the episode failed with an intent, as a person would press "give up".
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from dataclasses import dataclass, field
from typing import Any

from clients.session.client import SessionClient
from clients.session.errors import ClientTimeout
from clients.session.tasks import cancel_and_wait
from clients.sim_operator.assisted import ASSISTED_MODES, AssistHabits, assisted_pick_and_place
from clients.sim_operator.control import ControlLog
from clients.sim_operator.copilot import COPILOT, CopilotHabits, copilot_pick_and_place
from clients.sim_operator.corrector import AUTONOMY, CorrectorHabits, watch_autonomy
from clients.sim_operator.errors import EpisodeRunError
from clients.sim_operator.grasp import GraspStrategy
from clients.sim_operator.plans import PlanReport, TaskLayout, pick_and_place
from clients.sim_operator.runtime import OperatorRuntime
from protocol import EpisodeOutcome, Event, EventKind, IntentKind, TriggerKind

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class EpisodeLimits:
    start_timeout_s: float = 30.0
    """How long to wait for the server to start an episode before calling it a run failure."""
    patience_s: float = 90.0
    """How long the operator tries before ending the episode themselves."""
    end_wait_s: float = 4.0
    """After placing, how long to wait for the server's verdict before looking again."""
    end_timeout_s: float = 15.0
    """After asking to end, how long the server may take to end the episode."""


@dataclass
class EpisodeResult:
    episode: int | None
    seed: int | None
    outcome: str
    """The server's outcome: an `EpisodeOutcome` (``succeeded``, ``failed``, ``aborted``), or
    ``unknown`` if its ``episode_end`` said none."""
    reason: str | None
    wall_s: float
    """From the episode-start event to the episode-end event, on the operator's clock."""
    steps: int | None
    plan_runs: int
    plan: PlanReport = field(default_factory=PlanReport)
    sim_time_s: float | None = None
    """Simulated seconds at the end (the server's ``episode_end.sim_time``)."""
    loop_overruns: int | None = None
    """Control ticks that missed their deadline during the episode, as the states reported
    (the worker's counter at the last state seen minus at the first): a run with many is not
    real time."""
    mode: str = "teleop"
    target_object: str | None = None
    """The object the server put on the table (``episode_start.target_object``)."""
    reset_s: float | None = None
    """Operator's clock, from asking for this episode (the reset, or the session's start) to
    its start: operator time that is not in ``wall_s`` (None: joined mid-episode)."""
    controls: list[dict[str, Any]] = field(default_factory=list)
    """Every ``control`` change the server announced in the episode (`ControlChange.as_dict`):
    who drove from which step, and why."""

    @property
    def success(self) -> bool:
        return self.outcome == EpisodeOutcome.SUCCEEDED


class EventWatch:
    """Reads the client's event queue; returns the episode events asked for, records the
    ``control`` events in ``controls`` (the assisted plans read them), logs the others."""

    def __init__(self, client: SessionClient, controls: ControlLog | None = None) -> None:
        self.client = client
        self.controls = controls if controls is not None else ControlLog()

    async def next_of(self, kind: str, timeout_s: float | None) -> Event:
        loop = asyncio.get_running_loop()
        deadline = None if timeout_s is None else loop.time() + timeout_s
        while True:
            remaining = None if deadline is None else max(0.0, deadline - loop.time())
            event = await self.client.next_event(timeout=remaining)
            if event.kind == EventKind.CONTROL:
                self.controls.record(event.data, loop.time(), event.step)
            if event.kind == kind:
                return event
            log.debug("event %s %s", event.kind, event.data)


async def run_episode(
    client: SessionClient,
    runtime: OperatorRuntime,
    layout: TaskLayout,
    strategy: GraspStrategy,
    limits: EpisodeLimits,
    *,
    already_started: Event | None = None,
    mode: str = "teleop",
    habits: AssistHabits | None = None,
    copilot: CopilotHabits | None = None,
    corrector: CorrectorHabits | None = None,
) -> EpisodeResult:
    """Play one episode in the session's ``mode`` (teleop, or an assisted plan).

    Raises :class:`EpisodeRunError` (or a ``ClientError``) if it cannot run."""
    watch = EventWatch(client)
    loop = asyncio.get_running_loop()
    start = already_started
    asked_at = loop.time()
    if start is None:
        try:
            start = await watch.next_of(EventKind.EPISODE_START, limits.start_timeout_s)
        except ClientTimeout:
            raise EpisodeRunError(
                f"the server started no episode within {limits.start_timeout_s} s") from None
    started_at = loop.time()
    watch.controls.clear()  # a change announced before this episode started is the last one's
    reset_s = None if already_started is not None else started_at - asked_at
    runtime.reset_episode(start.episode)
    seed = _int_or_none(start.data.get("seed"))
    if seed is not None:
        # The operator's decisions depend on the episode's seed alone, not on what earlier
        # episodes of the session drew: the same seed gets the same person in every mode.
        runtime.reseed(seed)
    await _wait_for_episode_state(client, runtime, start.episode)
    first_overruns = _overruns(client)
    await runtime.wait(runtime.skill.reaction_delay_s)
    if mode != AUTONOMY:  # in autonomy the policy drives first: the operator watches
        await runtime.engage()

    end_task = asyncio.ensure_future(watch.next_of(EventKind.EPISODE_END, None))
    report = PlanReport()
    plan: asyncio.Future[PlanReport] | None = None
    plan_runs = 0
    try:
        while not end_task.done():
            plan_runs += 1
            if mode in ASSISTED_MODES:
                work = assisted_pick_and_place(runtime, layout, strategy, report, mode=mode,
                                               controls=watch.controls,
                                               habits=habits or AssistHabits())
            elif mode == AUTONOMY:
                work = watch_autonomy(runtime, layout, strategy, report, watch.controls,
                                      corrector or CorrectorHabits())
            elif mode == COPILOT:
                work = copilot_pick_and_place(runtime, layout, strategy, report,
                                              copilot or CopilotHabits())
            else:
                work = pick_and_place(runtime, layout, strategy, report)
            plan = asyncio.ensure_future(work)
            remaining = limits.patience_s - (loop.time() - started_at)
            await asyncio.wait({plan, end_task}, timeout=max(0.0, remaining),
                               return_when=asyncio.FIRST_COMPLETED)
            if end_task.done():
                break
            if not plan.done():  # out of patience in the middle of an attempt
                plan.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await plan
                await _give_up(client, start, end_task, limits)
                break
            plan.result()  # re-raise what stopped the plan (connection lost, stream failed)
            await asyncio.wait({end_task}, timeout=limits.end_wait_s)
            if end_task.done():
                break
            if loop.time() - started_at > limits.patience_s:
                await _give_up(client, start, end_task, limits)
                break
            # No verdict: open, lift away and look again (the plan starts with a fresh look).
            report.notes.append(f"no verdict after plan run {plan_runs}; trying again")
            report.grasped = report.placed = False
        end = end_task.result()
    finally:
        for task in (end_task, plan):
            await cancel_and_wait(task)
    wall = loop.time() - started_at
    # Counted from the server's announcements, not from the hand-overs the operator followed.
    takeovers = watch.controls.policy_takeovers()
    report.policy_grasps = len(takeovers)
    report.switcher_handovers = takeovers.count(TriggerKind.SWITCHER)
    last_overruns = _overruns(client)
    await runtime.release()
    sim_time = end.data.get("sim_time")
    return EpisodeResult(
        episode=end.episode,
        seed=_int_or_none(start.data.get("seed")),
        outcome=str(end.data.get("outcome", "unknown")),
        reason=end.data.get("reason"),
        wall_s=wall,
        steps=_int_or_none(end.data.get("steps")),
        plan_runs=plan_runs,
        plan=report,
        sim_time_s=float(sim_time) if isinstance(sim_time, int | float) else None,
        loop_overruns=(None if first_overruns is None or last_overruns is None
                       else max(0, last_overruns - first_overruns)),
        mode=mode,
        target_object=_str_or_none(start.data.get("target_object")),
        reset_s=reset_s,
        controls=[change.as_dict() for change in watch.controls.changes],
    )


async def _give_up(client: SessionClient, start: Event, end_task: asyncio.Future[Event],
                   limits: EpisodeLimits) -> None:
    """A person who gives up says the attempt failed (the record then says so too)."""
    log.info("operator gives up on episode %s", start.episode)
    await client.send_intent(IntentKind.MARK_FAILURE, source="ui")
    await asyncio.wait({end_task}, timeout=limits.end_timeout_s)
    if not end_task.done():
        raise EpisodeRunError("the server did not end the episode when asked")


async def _wait_for_episode_state(client: SessionClient, runtime: OperatorRuntime,
                                  episode: int | None, timeout_s: float = 10.0) -> None:
    """Wait for a state of the new episode (the reset scene), not one from before the reset."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while True:
        state = client.state
        if state is not None and (episode is None or state.episode == episode):
            await runtime.wait_for_state()
            return
        if loop.time() > deadline:
            raise EpisodeRunError(f"no state of episode {episode} within {timeout_s} s")
        await client.next_state(timeout=timeout_s)


def _overruns(client: SessionClient) -> int | None:
    state = client.state
    return None if state is None else int(state.timing.loop_overruns)


def _str_or_none(value: object) -> str | None:
    return value if isinstance(value, str) else None


def _int_or_none(value: object) -> int | None:
    return value if isinstance(value, int) else None
