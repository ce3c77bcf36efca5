"""`run_autonomy_eval`: the task policy in ``autonomy`` sessions of a real server, per seed,
with interventions off and with simulated correctors.

Arms, each playing the same seeds (a paired design):

- ``off``: interventions disabled. The session runs no failure detector (``autonomy``
  setting ``detectors: false``) and its operator is a watcher who never takes over
  (`clients.sim_operator.corrector.NEVER`): the policy drives every step until the task's
  verdict or the time limit. Its success is the policy's autonomous success, and each seed's
  outcome is the counterfactual of a take-over on that seed in the other arms.
- one arm per corrector preset (``expert``, ``novice``): the detectors on (with the
  uncertainty threshold given), the simulated corrector watching.

Each session plays a block of consecutive seeds; jobs interleave the arms block by block, so an
interrupted run holds about as many episodes of each. The loop is real time: overruns are in
the records (`EpisodeRecord.loop_overruns`). After the episodes, the recordings of the server
started here are read back to check that an ``off`` episode and a corrected one of the same
seed applied the same actions up to the take-over (`determinism`).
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
from typing import Any

import numpy as np

from clients.sim_operator import OperatorConfig
from clients.sim_operator.corrector import NEVER, get_corrector
from clients.sim_operator.episode import EpisodeLimits
from protocol.control_states import AUTONOMOUS_STATES, CORRECTION_STATES
from protocol.vocabulary import ControlSource
from server.evaluation.cells import Cell, seed_blocks
from server.evaluation.errors import EvaluationError
from server.evaluation.play import episode_counter, in_lanes, play_block
from server.evaluation.records import EpisodeRecord, RecordFile

Progress = Callable[[str], None]
OFF = "off"
DEFAULT_TIME_LIMIT_S = 30.0
"""Sim seconds per episode: `tandem eval policy`'s 600 steps, so the off arm is that protocol
through a server (the policy's own successes take 8-25 s, its first hand-overs come at 3-8 s)."""
JOB_STARTUP_S = 180.0
EPISODE_MARGIN_S = 60.0


def arm_cell(arm: str, device: str) -> Cell:
    """The records' cell of an arm (``autonomy-off``, ``autonomy-expert``, ...)."""
    return Cell(f"autonomy-{arm}", "autonomy", device)


@dataclass(frozen=True)
class AutonomyEvalConfig:
    seeds: tuple[int, ...]
    task: str = "pick_place"
    correctors: tuple[str, ...] = ("expert",)
    """The corrector arms (preset names), besides ``off``."""
    off: bool = True
    """Play the interventions-off arm (its outcomes are the detectors' counterfactuals)."""
    uncertainty_threshold: float | None = None
    """The corrector arms' uncertainty threshold (None: the checkpoint's, else the default)."""
    grasp_handoff: bool = True
    """The task policy hands its grasps to the grasp policy, as sessions do by default
    (`AutonomyConfig.grasp_handoff`); False: every arm's sessions are created without."""
    device: str = "controller"
    skill_of_corrector: bool = True
    """Each corrector moves with its own skill preset (expert, novice; False: expert)."""
    concurrency: int = 1
    block: int = 5
    time_limit_s: float = DEFAULT_TIME_LIMIT_S
    """The episode time limit of the server started here (``TANDEM_EPISODE_TIME_LIMIT_S``)."""
    results_path: Path = Path("autonomy_eval.jsonl")
    resume: bool = False
    server: str | None = None
    api_key: str | None = field(default=None, repr=False)
    data_dir: Path | None = None

    def __post_init__(self) -> None:
        if not self.seeds or min(self.seeds) < 0 or len(set(self.seeds)) != len(self.seeds):
            raise EvaluationError("seeds must be distinct and >= 0")
        for name in self.correctors:
            if name == NEVER.name or name == OFF:
                raise EvaluationError(f"{name!r} is not a corrector (the off arm is --no-off)")
            get_corrector(name)
        if not self.correctors and not self.off:
            raise EvaluationError("nothing to play: no corrector and no off arm")
        if self.concurrency < 1 or self.block < 1:
            raise EvaluationError("concurrency and block must be >= 1")
        if self.time_limit_s <= 0:
            raise EvaluationError("the time limit must be > 0")
        if self.uncertainty_threshold is not None and not self.uncertainty_threshold > 0:
            raise EvaluationError("the uncertainty threshold must be > 0")

    @property
    def arms(self) -> tuple[str, ...]:
        return ((OFF,) if self.off else ()) + self.correctors

    def session_settings(self, arm: str) -> dict[str, bool | int | float]:
        """The ``autonomy`` settings an arm's sessions are created with."""
        settings: dict[str, bool | int | float] = (
            {} if self.grasp_handoff else {"grasp_handoff": False})
        if arm == OFF:
            return {**settings, "detectors": False}
        if self.uncertainty_threshold is not None:
            settings["uncertainty_threshold"] = self.uncertainty_threshold
        return settings


@dataclass(frozen=True)
class Job:
    arm: str
    seeds: tuple[int, ...]


def plan_jobs(config: AutonomyEvalConfig, done: set[tuple[str, str, int]]) -> list[Job]:
    per_arm: dict[str, list[tuple[int, ...]]] = {}
    for arm in config.arms:
        cell = arm_cell(arm, config.device).name
        todo = tuple(s for s in sorted(config.seeds) if (config.task, cell, s) not in done)
        per_arm[arm] = seed_blocks(todo, config.block)
    jobs: list[Job] = []
    for index in range(max((len(b) for b in per_arm.values()), default=0)):
        jobs.extend(Job(arm, blocks[index]) for arm, blocks in per_arm.items()
                    if index < len(blocks))
    return jobs


@dataclass
class AutonomyRun:
    records: list[EpisodeRecord]
    run_errors: list[dict[str, Any]]
    server: str
    seconds: float
    determinism: list[dict[str, Any]] = field(default_factory=list)
    """Per corrected episode with a take-over whose seed the off arm played: the largest
    difference between the two runs' applied actions before the take-over."""


async def _play_job(job: Job, config: AutonomyEvalConfig, server: str, results: RecordFile,
                    collected: list[EpisodeRecord], errors: list[dict[str, Any]],
                    progress: Progress, counter: Iterator[int], total: int) -> None:
    corrector = NEVER if job.arm == OFF else get_corrector(job.arm)
    skill = corrector.skill if job.arm != OFF and config.skill_of_corrector else "expert"
    cell = arm_cell(job.arm, config.device)
    operator = OperatorConfig(
        server=server, api_key=config.api_key, task=config.task, mode="autonomy",
        device=config.device, episodes=len(job.seeds), seed=job.seeds[0], skill=skill,
        binary=True, operator=f"sim-{cell.name}", corrector=corrector, rest_timeout_s=180.0,
        autonomy=config.session_settings(job.arm),
        # The server's time limit ends every episode; the person never gives up before it.
        limits=EpisodeLimits(patience_s=config.time_limit_s * 3 + 60.0),
    )

    def describe(record: EpisodeRecord) -> str:
        takeovers = [c["trigger"] for c in takeover_changes(record)]
        return (f": {record.outcome} ({record.reason}) at {record.sim_time_s or 0:.1f} s sim, "
                f"{record.steps} steps, take-overs {takeovers or 'none'}, "
                f"{record.loop_overruns} overruns")

    await play_block(
        operator, task=config.task, cell=cell, seeds=job.seeds, robot=None,
        timeout_s=JOB_STARTUP_S + len(job.seeds) * (config.time_limit_s * 3 + EPISODE_MARGIN_S),
        label=job.arm, results=results, collected=collected, errors=errors, progress=progress,
        counter=counter, total=total, describe=describe)


def takeover_changes(record: EpisodeRecord) -> list[dict[str, Any]]:
    """The control changes that took the robot from the task policy (grasping or carrying
    included) for a correction, in order."""
    return [c for c in record.autonomy.get("controls", [])
            if c.get("previous_state") in AUTONOMOUS_STATES and c.get("state") in CORRECTION_STATES]


def run_autonomy_eval(config: AutonomyEvalConfig, progress: Progress = print) -> AutonomyRun:
    """Play every planned episode (starting a server unless ``config.server`` names one)."""
    results = RecordFile(config.results_path)
    previous: list[EpisodeRecord] = []
    if config.resume:
        previous, _ = results.load()
    elif results.path.exists() and results.path.stat().st_size > 0:
        raise EvaluationError(f"{results.path} exists; pass --resume to continue it or name "
                              "another --results file")
    jobs = plan_jobs(config, {r.key for r in previous})
    total = sum(len(j.seeds) for j in jobs)
    progress(f"{total} episodes to play ({len(previous)} already in {results.path}): arms "
             f"{', '.join(config.arms)}, {len(jobs)} sessions, {config.concurrency} at once")
    collected = list(previous)
    errors: list[dict[str, Any]] = []
    started = time.perf_counter()
    server = config.server or "(none started: nothing to play)"
    determinism: list[dict[str, Any]] = []
    if jobs:
        with _server(config, progress) as (server, api_key, data_dir):
            play = dataclasses.replace(config, api_key=api_key)
            asyncio.run(_play_all(jobs, play, server, results, collected, errors, progress))
            if data_dir is not None:
                determinism = check_determinism(collected, data_dir, config.device)
    return AutonomyRun(collected, errors, server, time.perf_counter() - started, determinism)


async def _play_all(jobs: list[Job], config: AutonomyEvalConfig, server: str,
                    results: RecordFile, collected: list[EpisodeRecord],
                    errors: list[dict[str, Any]], progress: Progress) -> None:
    total = sum(len(j.seeds) for j in jobs)
    counter = episode_counter(total)
    await in_lanes(jobs, config.concurrency, lambda job: _play_job(
        job, config, server, results, collected, errors, progress, counter, total))


@contextlib.contextmanager
def _server(config: AutonomyEvalConfig, progress: Progress
            ) -> Iterator[tuple[str, str | None, Path | None]]:
    """The server's URL, the key to call it with and its data directory (None: not ours)."""
    if config.server is not None:
        yield config.server, config.api_key, config.data_dir
        return
    from server.launcher import ServerProcess

    with contextlib.ExitStack() as stack:
        data_dir = config.data_dir
        if data_dir is None:
            data_dir = Path(stack.enter_context(tempfile.TemporaryDirectory(
                prefix="tandem-eval-autonomy-")))
        # Point clouds in the recordings are the costliest part of a step record and nothing
        # here reads them; the policy's own cloud does not depend on them.
        env = {"TANDEM_MAX_LIVE_SESSIONS": str(max(8, config.concurrency + 1)),
               "TANDEM_EPISODE_TIME_LIMIT_S": f"{config.time_limit_s:g}",
               "TANDEM_RECORD_POINTS": "0"}
        process = ServerProcess(Path(data_dir), env=env)
        progress(f"starting tandem serve (data in {process.data_dir})")
        stack.enter_context(process.running())
        progress(f"server up at {process.base_url}")
        yield process.base_url, process.api_key, Path(data_dir)


def _policy_actions(path: Path, until_step: int | None) -> np.ndarray:
    """The actions of the policy's steps from its first one, up to (not including)
    `until_step` (None: to the end), from a recording."""
    from storage.recording import read_episode

    _, steps, _ = read_episode(path)
    actions: list[np.ndarray] = []
    started = False
    for step in steps:
        if until_step is not None and step.episode_step >= until_step:
            break
        started = started or step.control_source == ControlSource.POLICY_TASK
        if started:
            actions.append(np.asarray(step.action, dtype=np.float64))
    return np.asarray(actions)


def _recording(data_dir: Path, record: EpisodeRecord) -> Path | None:
    from storage.recording.ids import episode_recording_id

    episode = record.autonomy.get("episode")
    if record.session_id is None or not isinstance(episode, int):
        return None
    name = episode_recording_id(record.session_id, episode)
    path = data_dir / "recordings" / record.session_id / f"{name}.mcap"
    return path if path.is_file() else None


def check_determinism(records: list[EpisodeRecord], data_dir: Path, device: str
                      ) -> list[dict[str, Any]]:
    """For each corrected episode with a take-over at step k whose seed the off arm played:
    the policy's applied actions before k in both runs (from each's first policy step), their
    largest difference, and whether they match (max |difference| < 1e-6)."""
    off_cell = arm_cell(OFF, device).name
    off = {r.seed: r for r in records if r.cell == off_cell}
    found: list[dict[str, Any]] = []
    for record in records:
        takeovers = takeover_changes(record)
        if record.cell == off_cell or not takeovers or record.seed not in off:
            continue
        mine, theirs = _recording(data_dir, record), _recording(data_dir, off[record.seed])
        if mine is None or theirs is None:
            continue
        step = takeovers[0].get("step")
        corrected = _policy_actions(mine, step if isinstance(step, int) else None)
        counterfactual = _policy_actions(theirs, None)[:len(corrected)]
        n = min(len(corrected), len(counterfactual))
        diff = (float(np.max(np.abs(corrected[:n] - counterfactual[:n]))) if n else 0.0)
        found.append({"cell": record.cell, "seed": record.seed, "steps": len(corrected),
                      "compared": n, "max_abs_diff": diff,
                      "same": n == len(corrected) and diff < 1e-6})
    return found
