"""Run a simulated operator against a server: create (or join) a session, play N episodes.

The split between the two kinds of failure matters to every caller (tests, benchmarks, CI):
an episode whose *task* fails is a result; an episode that cannot *run* — the server is
unreachable, refuses the token, drops the connection for good, reports a fatal error, or never
starts an episode — is a run error, recorded in ``RunSummary.run_error``, and the CLI exits
non-zero for it.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field

import numpy as np

from clients.session.client import ClientOptions, SessionClient
from clients.session.errors import ClientError, ClientTimeout
from clients.session.rest import SessionsApi, session_credentials
from clients.session.tasks import cancel_and_wait
from clients.sim_operator.alignment import TrackingAlignment
from clients.sim_operator.assisted import AssistHabits
from clients.sim_operator.copilot import CopilotHabits
from clients.sim_operator.corrector import CorrectorHabits
from clients.sim_operator.devices import make_device
from clients.sim_operator.episode import EpisodeLimits, EpisodeResult, run_episode
from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.grasp import get_strategy
from clients.sim_operator.plans import get_layout
from clients.sim_operator.runtime import OperatorRuntime
from clients.sim_operator.skill import get_skill
from clients.sim_operator.summary import RunSummary
from protocol import Event, EventKind, IntentKind, SessionStatus, TriggerKind

log = logging.getLogger(__name__)

Progress = Callable[[int, EpisodeResult], None]
Status = Callable[[str], None]


def _quiet(message: str) -> None:
    log.info("%s", message)


@dataclass(frozen=True)
class OperatorConfig:
    server: str = "http://127.0.0.1:8000"
    api_key: str | None = field(default=None, repr=False)
    """The API key of the REST calls (None: ``TANDEM_API_KEY``); an operator key creates
    sessions of its own name, so ``operator`` must be that name."""
    task: str = "pick_place"
    robot: str | None = None
    """None: the server's default robot (the welcome says which one it is)."""
    mode: str = "teleop"
    device: str = "controller"
    episodes: int = 1
    seed: int = 0
    object_split: str | None = None
    """A session this operator creates draws its targets from this split (None: the server's
    default, train)."""
    camera_jitter: float = 0.0
    """A session this operator creates re-mounts its depth camera this far (m) at every
    episode (0: the camera stays put)."""
    skill: str = "expert"
    binary: bool = False
    auth: str = "header"
    rate_hz: float = 30.0
    operator: str = "sim-operator"
    session_id: str | None = None
    """Join this existing session instead of creating one (needs ``token``)."""
    token: str | None = None
    end_session: bool = True
    """End a session this run created once it is done."""
    ping_interval_s: float = 1.0
    limits: EpisodeLimits = field(default_factory=EpisodeLimits)
    habits: AssistHabits = field(default_factory=AssistHabits)
    """How the operator uses an assisted mode (the session's mode, from the welcome)."""
    copilot: CopilotHabits = field(default_factory=CopilotHabits)
    """How long the operator waits on the hand policy in a ``copilot`` session."""
    corrector: CorrectorHabits = field(default_factory=CorrectorHabits)
    """When the operator steps in on the task policy in an ``autonomy`` session."""
    autonomy: dict[str, bool | int | float] | None = None
    """A session this operator creates runs these detector settings (``autonomy`` at
    creation; None: the server's defaults)."""
    ready_timeout_s: float = 120.0
    rest_timeout_s: float = 30.0
    """How long one REST call may take; creating a session waits for its worker's start,
    which on a loaded machine can take longer than the default."""

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise SimOperatorError("episodes must be >= 1")
        if (self.session_id is None) != (self.token is None):
            raise SimOperatorError("joining a session needs both a session id and its token")
        get_skill(self.skill)
        get_layout(self.task)
        make_device(self.device, np.random.default_rng(0))


async def run_operator(config: OperatorConfig, progress: Progress | None = None,
                       status: Status = _quiet,
                       connected: Callable[[RunSummary], None] | None = None) -> RunSummary:
    """Play ``config.episodes`` episodes; never raises a ``ClientError`` (see ``run_error``).

    ``progress`` hears about every finished episode, ``status`` about the steps in between,
    ``connected`` gets the summary once the session id and the robot are known.
    """
    summary = RunSummary(
        server=config.server, session_id=config.session_id, task=config.task, robot=config.robot,
        mode=config.mode, device=config.device, skill=config.skill,
        codec="binary" if config.binary else "json", episodes_requested=config.episodes,
    )
    async with SessionsApi(config.server, api_key=config.api_key,
                           timeout_s=config.rest_timeout_s) as api:
        created = False
        try:
            if config.session_id is None:
                options: dict[str, object] = (
                    {"object_split": config.object_split} if config.object_split else {})
                if config.camera_jitter:
                    options["camera_jitter"] = config.camera_jitter
                if config.autonomy is not None:
                    options["autonomy"] = dict(config.autonomy)
                answer = await api.create_session(
                    task=config.task, robot=config.robot, mode=config.mode,
                    operator=config.operator, seed=config.seed, **options)
                session_id, token = session_credentials(answer)
                created = True
                status(f"created session {session_id}; waiting for its simulator")
            else:
                session_id, token = config.session_id, config.token or ""
            summary.session_id = session_id
            detail = await api.wait_until(session_id, (SessionStatus.READY, SessionStatus.RUNNING,
                                                       SessionStatus.PAUSED),
                                          timeout_s=config.ready_timeout_s)
            await _play(config, api, session_id, token, detail, summary, progress, status,
                        connected)
        except ClientError as exc:
            summary.run_error = f"{type(exc).__name__}: {exc}"
            log.error("run error: %s", summary.run_error)
        finally:
            if created and config.end_session and summary.session_id is not None:
                with contextlib.suppress(ClientError):
                    await api.end(summary.session_id)
    return summary


async def _play(config: OperatorConfig, api: SessionsApi, session_id: str, token: str,
                detail: dict, summary: RunSummary, progress: Progress | None,
                status: Status, connected: Callable[[RunSummary], None] | None = None) -> None:
    # Separate streams: how many samples the device jitters depends on timing, but what the
    # operator decides (aim, mistakes, pauses) must be the same for the same seed.
    # (Decisions are reseeded from each episode's seed when it starts; see run_episode.)
    decisions, tremor, jitter = (np.random.default_rng([config.seed, k]) for k in range(3))
    options = ClientOptions(binary=config.binary, auth=config.auth,  # type: ignore[arg-type]
                            client_name="tandem-sim-operator")
    client = SessionClient(config.server, session_id, token, options)
    welcome = await client.connect()
    status(f"connected to {welcome.task} on {welcome.robot} ({welcome.control_hz:g} Hz control)")
    summary.robot = welcome.robot
    summary.mode = welcome.mode  # a joined session's mode is the server's, not the config's
    if connected is not None:
        connected(summary)
    summary.stats = client.stats
    device = make_device(config.device, jitter)
    runtime = OperatorRuntime(client, device, get_skill(config.skill),
                              TrackingAlignment.from_welcome(welcome.alignment), decisions,
                              tremor_rng=tremor,
                              rate_hz=config.rate_hz)
    strategy = get_strategy(welcome.robot)
    device.grasp_style = strategy.hand_style
    layout = get_layout(welcome.task)
    stream = asyncio.create_task(runtime.run(), name="sim-operator-stream")
    pinger = asyncio.create_task(_ping_forever(client, config.ping_interval_s))
    try:
        await device.announce(client, config.rate_hz, config.operator)
        if detail.get("status") in (SessionStatus.READY, SessionStatus.PAUSED):
            await api.start(session_id)  # starts a ready session, resumes a paused one
        running = await _running_episode(client, welcome.episode)
        for index in range(config.episodes):
            already: Event | None = None
            if index == 0 and running:
                # Joined mid-episode: play the rest of it.
                already = Event(seq=0, t=0.0, kind=EventKind.EPISODE_START,
                                episode=welcome.episode)
            elif index > 0 or running is False:
                await client.send_intent(IntentKind.RESET, source="ui")
            status(f"episode {index + 1}/{config.episodes}: playing")
            result = await _guarded(stream, run_episode(
                client, runtime, layout, strategy, config.limits, already_started=already,
                mode=welcome.mode, habits=config.habits, copilot=config.copilot,
                corrector=config.corrector))
            summary.episodes.append(result)
            if progress is not None:
                progress(index, result)
    finally:
        for task in (pinger, stream):
            await cancel_and_wait(task)
        await client.close()


async def _running_episode(client: SessionClient, welcome_episode: int | None) -> bool | None:
    """For a joined session: True if an episode is running now, False if between episodes,
    None if no episode has started yet (the start command will start one)."""
    if welcome_episode is None:
        return None
    with contextlib.suppress(ClientTimeout):
        await client.next_state(timeout=5.0)
    state = client.state
    # Between episodes the arbiter holds the robot under the trigger ``episode_end``.
    return not (state is None or state.control.trigger == TriggerKind.EPISODE_END)


async def _guarded(stream: asyncio.Task[None], work: Awaitable[EpisodeResult]) -> EpisodeResult:
    """Run ``work`` but fail fast if the operator's stream dies (a lost connection)."""
    episode = asyncio.ensure_future(work)
    await asyncio.wait({episode, stream}, return_when=asyncio.FIRST_COMPLETED)
    if not episode.done():
        await cancel_and_wait(episode)
        exc = stream.exception() if not stream.cancelled() else None
        if isinstance(exc, ClientError):
            raise exc
        raise SimOperatorError(f"the operator stream stopped: {exc!r}")
    return episode.result()


async def _ping_forever(client: SessionClient, interval_s: float) -> None:
    while True:
        await asyncio.sleep(interval_s)
        with contextlib.suppress(ClientError):
            await client.ping(timeout=max(1.0, interval_s * 2))
