"""`run_modes_eval`: simulated operators play every (task, cell, seed) through a real server.

Each session plays a block of consecutive seeds (episode i of a session resets with its seed
+ i), so a worker's start-up (simulator, policies) is paid once per block, not per episode.
Jobs are ordered block by block across cells, so an interrupted run holds about as many
episodes of every cell. ``concurrency`` sessions run at once; the session loop is fixed-rate
real time, so more than the CPUs can hold shows as loop overruns in the records, not as a
different result silently.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from clients.sim_operator import OperatorConfig
from clients.sim_operator.assisted import AssistHabits
from clients.sim_operator.episode import EpisodeLimits
from server.evaluation import DEFAULT_PATIENCE_S
from server.evaluation.cells import (
    CELLS,
    OBJECT_SPLITS,
    TABLE_I_CELLS,
    Cell,
    episode_seeds,
    seed_blocks,
)
from server.evaluation.errors import EvaluationError
from server.evaluation.play import episode_counter, in_lanes, play_block
from server.evaluation.records import EpisodeRecord, RecordFile

Progress = Callable[[str], None]
JOB_STARTUP_S = 180.0
"""Budget for a session to start (worker, simulator, policies) before its first episode."""
EPISODE_MARGIN_S = 60.0
"""Budget per episode beyond the operator's patience (reset, verdict, recording close)."""



@dataclass(frozen=True)
class ModesEvalConfig:
    tasks: tuple[str, ...] = ("pick_place",)
    cells: tuple[Cell, ...] = tuple(CELLS[name] for name in TABLE_I_CELLS)
    episodes: int = 30
    first_seed: int = 0
    concurrency: int = 1
    block: int = 5
    robot: str | None = None
    """None: the server's default robot."""
    skill: str = "expert"
    habits: AssistHabits = field(default_factory=lambda: AssistHabits(press_at="object"))
    """How the simulated operators use the assisted modes (``AssistHabits``, which checks its
    own fields). ``assist-manual`` presses with the open hand over the object, the wrist as it
    is (a person who has watched the policy turn the wrist itself); ``assist-neural`` holds
    there for the switcher, where the recordings of ``tandem collect switcher`` press and the
    shipped switcher was trained on them."""
    object_split: str = "train"
    """Split the sessions draw target objects from: train or held_out."""
    patience_s: float = DEFAULT_PATIENCE_S
    results_path: Path = Path("modes_eval.jsonl")
    resume: bool = False
    """Skip the (task, cell, seed) triples ``results_path`` already holds."""
    server: str | None = None
    """Use this running server instead of starting one."""
    api_key: str | None = field(default=None, repr=False)
    """The key for ``server`` (None: ``TANDEM_API_KEY``); a server started here is called with
    the admin key its first start wrote."""
    data_dir: Path | None = None
    """Data directory of the server started here (None: a temporary one)."""
    server_env: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.object_split not in OBJECT_SPLITS:
            raise EvaluationError(f"object split must be one of {', '.join(OBJECT_SPLITS)}, "
                                  f"got {self.object_split!r}")
        if self.concurrency < 1:
            raise EvaluationError("concurrency must be >= 1")
        if self.patience_s <= 0:
            raise EvaluationError("patience must be > 0")
        episode_seeds(self.first_seed, self.episodes)
        if not self.tasks or not self.cells:
            raise EvaluationError("need at least one task and one cell")


@dataclass(frozen=True)
class Job:
    task: str
    cell: Cell
    seeds: tuple[int, ...]


def plan_jobs(config: ModesEvalConfig, done: set[tuple[str, str, int]]) -> list[Job]:
    """Every (task, cell, block of seeds) still to play, interleaved block by block."""
    seeds = episode_seeds(config.first_seed, config.episodes)
    per_cell: dict[tuple[str, str], list[tuple[int, ...]]] = {}
    for task in config.tasks:
        for cell in config.cells:
            todo = tuple(s for s in seeds if (task, cell.name, s) not in done)
            per_cell[(task, cell.name)] = seed_blocks(todo, config.block)
    jobs: list[Job] = []
    rounds = max((len(blocks) for blocks in per_cell.values()), default=0)
    for index in range(rounds):
        for task in config.tasks:
            for cell in config.cells:
                blocks = per_cell[(task, cell.name)]
                if index < len(blocks):
                    jobs.append(Job(task, cell, blocks[index]))
    return jobs


@dataclass
class EvalRun:
    records: list[EpisodeRecord]
    run_errors: list[dict]
    server: str
    seconds: float
    planned_episodes: int
    robot: str | None


async def _play_job(job: Job, config: ModesEvalConfig, server: str, results: RecordFile,
                    collected: list[EpisodeRecord], errors: list[dict], progress: Progress,
                    counter: Iterator[int], total: int) -> None:
    operator = OperatorConfig(
        server=server, api_key=config.api_key, task=job.task, robot=config.robot,
        mode=job.cell.mode,
        device=job.cell.device, episodes=len(job.seeds), seed=job.seeds[0], skill=config.skill,
        object_split=config.object_split,
        binary=True, operator=f"sim-{job.cell.name}",
        limits=EpisodeLimits(patience_s=config.patience_s),
        habits=config.habits,
    )

    def describe(record: EpisodeRecord) -> str:
        overruns = "" if record.loop_overruns is None else f", {record.loop_overruns} overruns"
        return (f" ({record.target_object}): {record.outcome} ({record.reason}) in "
                f"{record.wall_s:.1f} s, {record.steps} steps{overruns}")

    await play_block(
        operator, task=job.task, cell=job.cell, seeds=job.seeds, robot=config.robot,
        timeout_s=JOB_STARTUP_S + len(job.seeds) * (config.patience_s + EPISODE_MARGIN_S),
        label=f"{job.task} {job.cell.name}", results=results, collected=collected,
        errors=errors, progress=progress, counter=counter, total=total, describe=describe)


async def _play_all(jobs: list[Job], config: ModesEvalConfig, server: str, results: RecordFile,
                    collected: list[EpisodeRecord], errors: list[dict],
                    progress: Progress) -> None:
    total = sum(len(j.seeds) for j in jobs)
    counter = episode_counter(total)
    await in_lanes(jobs, config.concurrency, lambda job: _play_job(
        job, config, server, results, collected, errors, progress, counter, total))


def run_modes_eval(config: ModesEvalConfig, progress: Progress = print) -> EvalRun:
    """Play every planned episode (starting a server unless ``config.server`` names one)."""
    results = RecordFile(config.results_path)
    previous: list[EpisodeRecord] = []
    if config.resume:
        previous, _ = results.load()  # seeds whose session errored are played again
    else:
        if results.path.exists() and results.path.stat().st_size > 0:
            raise EvaluationError(f"{results.path} exists; pass --resume to continue it or "
                                  "name another --results file")
    done = {r.key for r in previous}
    jobs = plan_jobs(config, done)
    planned = sum(len(j.seeds) for j in jobs)
    progress(f"{planned} episodes to play ({len(previous)} already in {results.path}), "
             f"{len(jobs)} sessions, {config.concurrency} at once")
    collected: list[EpisodeRecord] = list(previous)
    errors: list[dict] = []
    started = time.perf_counter()
    server = config.server or "(none started: nothing to play)"
    if jobs:
        with _server(config, progress) as (server, api_key):
            config = dataclasses.replace(config, api_key=api_key)
            asyncio.run(_play_all(jobs, config, server, results, collected, errors, progress))
    robots = {r.robot for r in collected if r.robot is not None}
    return EvalRun(records=collected, run_errors=errors, server=server,
                   seconds=time.perf_counter() - started, planned_episodes=planned,
                   robot=robots.pop() if len(robots) == 1 else config.robot)


@contextlib.contextmanager
def _server(config: ModesEvalConfig, progress: Progress) -> Iterator[tuple[str, str | None]]:
    """The server's URL and the key to call it with."""
    if config.server is not None:
        yield config.server, config.api_key
        return
    from server.launcher import ServerProcess

    with contextlib.ExitStack() as stack:
        data_dir = config.data_dir
        if data_dir is None:
            data_dir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="tandem-eval-")))
        env = {"TANDEM_MAX_LIVE_SESSIONS": str(max(8, config.concurrency + 1)),
               **config.server_env}
        process = ServerProcess(Path(data_dir), env=env)
        progress(f"starting tandem serve (data in {process.data_dir})")
        stack.enter_context(process.running())
        progress(f"server up at {process.base_url}")
        yield process.base_url, process.api_key
