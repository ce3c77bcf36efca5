"""Switcher training data the way the issue asks for it: `assist-manual` episodes that simulated
operators record *through the server*, so they land in its database and object store exactly
like a human's, and `tandem train switcher --from-db` reads them back from there.

A real `tandem serve` is started on the data directory (or a running one is used), C simulated
operators each create an `assist-manual` session and play their share of the episodes; each
presses ``request_grasp`` at its own moment of hand-over (that step is the switch frame the
switcher learns). The report counts how many stored episodes really handed over, from the
index, because that, not the number of episodes played, is the training set.
"""

from __future__ import annotations

import asyncio
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from clients.sim_operator import OperatorConfig, run_operator
from clients.sim_operator.assisted import AssistHabits
from clients.sim_operator.episode import EpisodeLimits, EpisodeResult
from clients.sim_operator.summary import RunSummary
from server.launcher import ServerProcess
from sim.pointcloud import MAX_CAMERA_JITTER

MODE = "assist-manual"
OPERATOR_NAME = "sim-collect"
Progress = Callable[[str], None]


@dataclass(frozen=True)
class CollectConfig:
    episodes: int
    concurrency: int = 1
    task: str = "pick_place"
    device: str = "controller"
    skill: str = "expert"
    patience_s: float = EpisodeLimits.patience_s
    """How long an operator tries an episode before ending it. The switcher learns from the
    first hand-over and the frames around it, so a short patience only shortens the part of a
    failing episode it does not use."""
    camera_jitter: float = 0.0
    """m the sessions re-mount their depth camera at every episode (0: it stays put): data
    from many camera placements, which the base-frame cloud is invariant to and the
    camera-frame one is not (Table III's Cam Coord PC ablation)."""
    habits: AssistHabits = field(
        default_factory=lambda: AssistHabits(press_at="object", press_lead_s=0.2))
    """How the simulated operators hand over (``AssistHabits``, which checks its own fields);
    their presses are the switch frames the switcher learns. By default they press with the
    open hand over the object, the wrist as it is (``assist-neural`` operators of `tandem eval
    modes` hold there), 0.2 s before their own reach ends. Pressed on sight, every hand-over
    follows a still hand that a single-frame switcher cannot tell from the switch frame, and it
    stays under p = 0.9; pressed 0.2 s ahead it learns the arrival (docs/benchmarks.md, Table
    III). ``press_at`` ``hover`` and ``pregrasp`` turn the wrist into the operator's own grasp
    first (the earlier recordings)."""
    seed: int = 0
    """Operator i plays seeds ``seed + 10000 * i + k``: reproducible and disjoint."""
    data_dir: Path | None = None
    """The server's data directory (default: ``TANDEM_DATA_DIR``, what `train --from-db` reads)."""
    server_url: str | None = None
    """Use this running server instead of starting one (its own data directory then)."""
    api_key: str | None = field(default=None, repr=False)
    """The key for ``server_url`` (None: ``TANDEM_API_KEY``)."""
    server_env: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.episodes < 1 or self.concurrency < 1:
            raise ValueError("episodes and concurrency must be >= 1")
        if not 0.0 <= self.camera_jitter <= MAX_CAMERA_JITTER:
            raise ValueError(f"camera jitter must be in [0, {MAX_CAMERA_JITTER}] m")

    def shares(self) -> list[int]:
        """Episodes per operator (no operator gets zero)."""
        workers = min(self.concurrency, self.episodes)
        base, extra = divmod(self.episodes, workers)
        return [base + (1 if w < extra else 0) for w in range(workers)]


@dataclass
class CollectReport:
    episodes_requested: int
    episodes_run: int
    handed_over: int | None
    """Stored episodes of this run with a grasp-policy segment: usable switcher examples
    (None when an external server's database is not ours to read)."""
    successes: int
    run_errors: list[str]
    sessions: list[str]
    seconds: float
    server_url: str
    data_dir: str | None

    @property
    def episodes_per_hour(self) -> float:
        return 3600.0 * self.episodes_run / self.seconds if self.seconds > 0 else 0.0

    def as_dict(self) -> dict[str, Any]:
        return {**vars(self), "episodes_per_hour": round(self.episodes_per_hour, 1)}


async def _play(url: str, api_key: str | None, config: CollectConfig, progress: Progress
                ) -> list[RunSummary]:
    async def one(index: int, episodes: int) -> RunSummary:
        done = 0

        def tick(_: int, result: EpisodeResult) -> None:
            nonlocal done
            done += 1
            progress(f"[collect] operator {index}: episode {done}/{episodes} {result.outcome}"
                     f" ({result.wall_s:.0f} s)")

        return await run_operator(OperatorConfig(
            server=url, api_key=api_key, task=config.task, mode=MODE, device=config.device,
            episodes=episodes,
            seed=config.seed + 10000 * index, skill=config.skill, operator=OPERATOR_NAME,
            camera_jitter=config.camera_jitter,
            limits=EpisodeLimits(patience_s=config.patience_s),
            habits=config.habits,
        ), progress=tick)

    return list(await asyncio.gather(*(one(i, n) for i, n in enumerate(config.shares()))))


def _handed_over(data_dir: Path, sessions: list[str]) -> int:
    from server.policies.storage_access import open_server_storage
    from server.settings import TandemSettings
    from storage.db import ControlSource, EpisodeFilter, count_episodes

    # The settings the server child had: the same environment, this data directory.
    database, _ = open_server_storage(TandemSettings(data_dir=data_dir).database_url)
    try:
        with database.read() as tx:
            return sum(count_episodes(tx, EpisodeFilter(
                session_id=uuid.UUID(s), mode=MODE, control_source=ControlSource.POLICY_GRASP,
                limit=None)) for s in sessions)
    finally:
        database.close()


def collect_switcher_episodes(config: CollectConfig, progress: Progress = print
                              ) -> CollectReport:
    """Run the collection; blocks until every operator is done (or failed)."""
    started = time.perf_counter()
    server: ServerProcess | None = None
    data_dir = config.data_dir
    if config.server_url is None:
        if data_dir is None:
            from server.settings import TandemSettings

            data_dir = TandemSettings().data_dir
        env = {"TANDEM_MAX_LIVE_SESSIONS": str(max(8, config.concurrency)), **config.server_env}
        server = ServerProcess(data_dir, env).start()
        data_dir = server.data_dir  # absolute: where the server keeps it
        progress(f"[collect] server {server.base_url} on {data_dir}")
    url = config.server_url or (server.base_url if server is not None else "")
    api_key = server.api_key if server is not None else config.api_key
    try:
        summaries = asyncio.run(_play(url, api_key, config, progress))
    finally:
        if server is not None:
            server.stop()  # ends the sessions: recordings are closed and published
    sessions = [s.session_id for s in summaries if s.session_id]
    handed = _handed_over(data_dir, sessions) if server is not None and data_dir else None
    return CollectReport(
        episodes_requested=config.episodes,
        episodes_run=sum(len(s.episodes) for s in summaries),
        handed_over=handed,
        successes=sum(s.successes for s in summaries),
        run_errors=[s.run_error for s in summaries if s.run_error],
        sessions=sessions, seconds=round(time.perf_counter() - started, 1),
        server_url=url, data_dir=str(data_dir) if data_dir else None,
    )
