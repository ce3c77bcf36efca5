"""`tandem collect switcher-heldout`: the held-out episodes of the shipped switcher, recorded
again through a real server, and their features written beside the checkpoints.

The shipped switcher (`policies/checkpoints/switcher*.pt`) learnt 320 of 400 `assist-manual`
recordings of six `tandem collect switcher` commands (`SHIPPED_COLLECTION`) and was measured on
the other 80, chosen by a hash of their episode ids (`policies.switcher.dataset.split_episodes`).
Those recordings did not ship. What an episode was is recoverable from the checkpoint's metadata
alone: its id is ``<session id>-<index in session>``, session ids are UUIDv7 and sort by creation
time, each command made its sessions one per operator at once (operator ``i`` first plays seed
``seed + 10000 * i``: `CollectConfig.seed`), so the sessions in creation order, three per
command in command order, give every episode's seed, ``seed + 10000 * i + index``, and its
operator (device, skill, patience). `held_out_plan` does that and checks it against the episode
counts the metadata lists per session.

A session plays consecutive seeds (`server.worker`: episode ``k`` is seed ``session seed + k``),
so each run of consecutive held-out indices of one original session is played by one new
session seeded at its first index (`replays`). Seeds fix the scene, the target object, the
camera's re-mount and the operator's decisions (aim, pauses, mistakes); they do not fix the
real-time interleaving of operator and simulator, nor the operator's tremor and device noise,
whose streams run over a whole session. So the same seed records a similar, not an identical,
episode (two runs of one seed differ by a frame in length: docs/benchmarks.md "Table III out
of the box").
"""

from __future__ import annotations

import asyncio
import time
import uuid
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from clients.sim_operator import OperatorConfig, run_operator
from clients.sim_operator.assisted import AssistHabits
from clients.sim_operator.episode import EpisodeLimits
from policies.errors import DatasetError
from server.collect.switcher import MODE, CollectConfig
from server.launcher import ServerProcess
from storage.recording.errors import InvalidRecordError
from storage.recording.ids import parse_episode_recording_id

OPERATOR_NAME = "sim-heldout"
Progress = Callable[[str], None]


@dataclass(frozen=True)
class CollectCommand:
    """One `tandem collect switcher` command of a recorded training set."""

    seed: int
    episodes: int
    device: str
    skill: str
    patience_s: float
    concurrency: int = 3
    camera_jitter: float = 0.15
    press_at: str = "object"
    press_lead_s: float = 0.2
    task: str = "pick_place"

    def shares(self) -> list[int]:
        """Episodes per operator, as the command shared them."""
        return CollectConfig(episodes=self.episodes, concurrency=self.concurrency).shares()

    def flags(self) -> str:
        return (f"--episodes {self.episodes} --concurrency {self.concurrency} --seed {self.seed} "
                f"--device {self.device} --skill {self.skill} --patience {self.patience_s:g} "
                f"--camera-jitter {self.camera_jitter:g} --press-at {self.press_at} "
                f"--press-lead {self.press_lead_s:g}")


SHIPPED_COLLECTION: tuple[CollectCommand, ...] = (
    CollectCommand(5000, 80, "controller", "expert", 15.0),
    CollectCommand(6000, 60, "vr", "expert", 15.0),
    CollectCommand(7000, 60, "vr", "novice", 25.0),
    CollectCommand(8000, 80, "controller", "expert", 15.0),
    CollectCommand(9000, 60, "vr", "expert", 15.0),
    CollectCommand(10000, 60, "vr", "novice", 25.0),
)
"""The commands, in the order they ran, that recorded the shipped switcher's 400 episodes
(docs/benchmarks.md, "The shipped switcher: 400 server recordings"; the checkpoints'
``trained_on.note``)."""


@dataclass(frozen=True)
class HeldOutEpisode:
    """A checkpoint's held-out episode and how to play it again."""

    original_id: str
    seed: int
    command: CollectCommand


def _session_and_index(episode_id: str) -> tuple[str, int]:
    try:
        session, index = parse_episode_recording_id(episode_id)
        uuid.UUID(session)
    except (InvalidRecordError, ValueError):
        raise DatasetError(f"{episode_id!r} is not a <session id>-<index> episode id") from None
    return session, index


def held_out_plan(
    metadata: Mapping[str, Any], collection: Sequence[CollectCommand] = SHIPPED_COLLECTION
) -> list[HeldOutEpisode]:
    """The held-out episodes of a checkpoint trained on `collection`'s recordings, in the order
    its metadata lists them, each with its seed and command."""
    trained_on = metadata.get("trained_on") or {}
    all_ids = list(trained_on.get("episode_ids") or [])
    held_out = list(metadata.get("held_out_episode_ids") or [])
    if trained_on.get("source") != "storage" or not all_ids or not held_out:
        raise DatasetError("the checkpoint lists no recorded training episodes and held-out "
                           "split to record again (trained_on.episode_ids, held_out_episode_ids)")
    counts = Counter(_session_and_index(i)[0] for i in all_ids)
    sessions = sorted(counts, key=lambda s: uuid.UUID(s).int)  # UUIDv7: creation order
    expected = [(c, rank) for c in collection for rank in range(len(c.shares()))]
    if len(sessions) != len(expected):
        raise DatasetError(f"the checkpoint's episodes come from {len(sessions)} sessions; the "
                           f"collection it is said to be made by had {len(expected)}")
    where: dict[str, tuple[CollectCommand, int]] = {}
    for session, (command, rank) in zip(sessions, expected, strict=True):
        if counts[session] != command.shares()[rank]:
            raise DatasetError(
                f"session {session} holds {counts[session]} of the checkpoint's episodes; "
                f"operator {rank} of `tandem collect switcher {command.flags()}` played "
                f"{command.shares()[rank]}: not the collection it was made by")
        where[session] = (command, rank)
    plan = []
    for original in held_out:
        session, index = _session_and_index(original)
        if session not in where:
            raise DatasetError(f"held-out episode {original} is not among the training episodes' "
                               "sessions")
        command, rank = where[session]
        plan.append(HeldOutEpisode(original, command.seed + 10000 * rank + index, command))
    return plan


@dataclass(frozen=True)
class Replay:
    """One session to play: `episodes` consecutive seeds from `seed`, as `command`'s operator."""

    seed: int
    episodes: int
    command: CollectCommand


def replays(plan: Sequence[HeldOutEpisode]) -> list[Replay]:
    """Sessions that play the seeds of `plan`, one per run of consecutive seeds of a command."""
    out: list[Replay] = []
    for episode in sorted(plan, key=lambda e: e.seed):
        last = out[-1] if out else None
        if last is not None and last.command == episode.command and \
                last.seed + last.episodes == episode.seed:
            out[-1] = Replay(last.seed, last.episodes + 1, last.command)
        else:
            out.append(Replay(episode.seed, 1, episode.command))
    return out


@dataclass
class HeldOutCollectReport:
    planned: int
    already_recorded: int
    sessions_played: int
    episodes_played: int
    recorded: int
    """Planned seeds with a recorded hand-over after the collection."""
    missing_seeds: list[int]
    run_errors: list[str]
    seconds: float
    data_dir: str
    out: str | None = None
    file_bytes: int | None = None

    def as_dict(self) -> dict[str, Any]:
        return dict(vars(self))


def _recorded(data_dir: Path, plan: Sequence[HeldOutEpisode], n_points: int):
    """{seed: SwitcherEpisode} for the planned seeds recorded (with a manual hand-over) in the
    data directory by this command's operator; the latest recording of a seed wins."""
    from policies.switcher.recorded import switcher_episode_from_recording
    from server.policies.storage_access import open_server_storage
    from server.settings import TandemSettings
    from storage.db import EpisodeFilter, EpisodeStatus, list_episodes

    wanted = {e.seed for e in plan}
    settings = TandemSettings(data_dir=data_dir)  # what the server child had
    database, store = open_server_storage(settings.database_url, settings.object_store_url)
    try:
        with database.read() as tx:
            rows = [(e.seed, e.recording_key) for e in list_episodes(tx, EpisodeFilter(
                mode=MODE, operator=OPERATOR_NAME, sort="started_at", limit=None,
                status=(EpisodeStatus.SUCCEEDED, EpisodeStatus.FAILED, EpisodeStatus.ABORTED)))
                if e.seed in wanted and e.recording_key]
        found = {}
        scratch = data_dir / "cache" / "heldout-read"
        scratch.mkdir(parents=True, exist_ok=True)
        for seed, key in rows:
            local = store.get_file(key, scratch / f"{seed}.mcap")
            try:
                episode = switcher_episode_from_recording(local, n_points)
            finally:
                local.unlink(missing_ok=True)
            if episode is not None:
                found[seed] = episode
        return found
    finally:
        database.close()


async def _play(url: str, api_key: str | None, todo: Sequence[Replay], concurrency: int,
                progress: Progress):
    queue: asyncio.Queue[Replay] = asyncio.Queue()
    for replay in todo:
        queue.put_nowait(replay)
    summaries = []
    done = 0

    async def worker() -> None:
        nonlocal done
        while not queue.empty():
            replay = queue.get_nowait()
            c = replay.command
            summary = await run_operator(OperatorConfig(
                server=url, api_key=api_key, task=c.task, mode=MODE, device=c.device,
                episodes=replay.episodes,
                seed=replay.seed, skill=c.skill, operator=OPERATOR_NAME,
                camera_jitter=c.camera_jitter, limits=EpisodeLimits(patience_s=c.patience_s),
                habits=AssistHabits(press_at=c.press_at, press_lead_s=c.press_lead_s)))
            summaries.append(summary)
            done += 1
            outcomes = ", ".join(e.outcome for e in summary.episodes)
            progress(f"[heldout] session {done}/{len(todo)}: seeds {replay.seed}.."
                     f"{replay.seed + replay.episodes - 1} ({c.device}, {c.skill}): {outcomes}"
                     + (f"; run error: {summary.run_error}" if summary.run_error else ""))

    await asyncio.gather(*(worker() for _ in range(min(concurrency, len(todo)))))
    return summaries


def collect_heldout(plan: Sequence[HeldOutEpisode], data_dir: Path, concurrency: int = 2,
                    progress: Progress = print, attempts: int = 2, n_points: int = 256):
    """Record the seeds of `plan` not yet recorded in `data_dir` (retrying seeds without a
    hand-over up to `attempts` times); returns ({seed: episode} of what is recorded, report)."""
    if concurrency < 1 or attempts < 1:
        raise ValueError("concurrency and attempts must be >= 1")
    started = time.perf_counter()
    data_dir = Path(data_dir).absolute()
    found = _recorded(data_dir, plan, n_points) if (data_dir / "tandem.db").is_file() else {}
    already = len(found)
    if already:
        progress(f"[heldout] {already} of {len(plan)} seeds already recorded in {data_dir}")
    sessions = played = 0
    errors: list[str] = []
    for attempt in range(attempts):
        todo = replays([e for e in plan if e.seed not in found])
        if not todo:
            break
        progress(f"[heldout] attempt {attempt + 1}: {sum(r.episodes for r in todo)} episodes in "
                 f"{len(todo)} sessions, {concurrency} at a time")
        env = {"TANDEM_MAX_LIVE_SESSIONS": str(max(8, concurrency))}
        server = ServerProcess(data_dir, env).start()
        progress(f"[heldout] server {server.base_url} on {server.data_dir}")
        try:
            summaries = asyncio.run(_play(server.base_url, server.api_key, todo, concurrency,
                                          progress))
        finally:
            server.stop()  # ends the sessions: recordings are closed and published
        sessions += len(summaries)
        played += sum(len(s.episodes) for s in summaries)
        errors += [s.run_error for s in summaries if s.run_error]
        found = _recorded(data_dir, plan, n_points)
    missing = sorted(e.seed for e in plan if e.seed not in found)
    report = HeldOutCollectReport(
        planned=len(plan), already_recorded=already, sessions_played=sessions,
        episodes_played=played, recorded=len(plan) - len(missing), missing_seeds=missing,
        run_errors=errors, seconds=round(time.perf_counter() - started, 1),
        data_dir=str(data_dir))
    return found, report


def write_heldout_features(out: Path, plan: Sequence[HeldOutEpisode], found: Mapping[int, Any],
                           checkpoint_version: str, provenance: Mapping[str, Any]) -> Path:
    """The recorded episodes of `plan`, in its order, as a held-out feature file."""
    from policies.switcher.heldout import save_heldout_features

    missing = [e.seed for e in plan if e.seed not in found]
    if missing:
        raise DatasetError(f"{len(missing)} of the {len(plan)} held-out seeds have no recorded "
                           f"hand-over (e.g. {missing[0]}); run the command again to retry them")
    return save_heldout_features(
        out, [found[e.seed] for e in plan], [e.original_id for e in plan],
        {**provenance, "checkpoint": checkpoint_version,
         "seeds": [e.seed for e in plan],
         "operators": [f"{e.command.device}/{e.command.skill}" for e in plan],
         "collection": [asdict(c) for c in SHIPPED_COLLECTION]})
