"""End-to-end switcher workflow behind `tandem train switcher` and `tandem eval switcher`:
get episodes (simulated operators or storage), split 80/20, train the default model and the
three ablations, save checkpoints, and report Table III on the held-out 20 %."""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from policies.checkpoints import CHECKPOINT_DIR
from policies.switcher.checkpoint import load_switcher, save_switcher
from policies.switcher.dataset import SwitcherEpisode, load_episodes, save_episodes, split_episodes
from policies.switcher.evaluation import SwitcherEvaluation, evaluate_switcher
from policies.switcher.features import VARIANTS
from policies.switcher.sim_episodes import approach_episodes_by_id, simulated_approach_episodes
from policies.switcher.training import SwitcherTrainConfig, train_switcher
from sim.assets import TANDEM_DATA_DIR

if TYPE_CHECKING:
    from storage.db import Database
    from storage.objectstore import ObjectStore

Progress = Callable[[str], None]


def checkpoint_path(variant: str, directory: Path = CHECKPOINT_DIR) -> Path:
    """`switcher.pt` for the default model, `switcher_<variant>.pt` for an ablation."""
    return directory / ("switcher.pt" if variant == "default" else f"switcher_{variant}.pt")


@dataclass(frozen=True)
class SimDataSpec:
    """Which simulated episodes: reproducible from these fields alone."""

    n_episodes: int = 200
    seed: int = 0
    task: str = "pick_place"
    robot: str = "xarm7_ability"
    workers: int = 2

    def cache_path(self) -> Path:
        """Where generated episodes are kept between runs (under the data dir, not in git)."""
        return TANDEM_DATA_DIR / "data" / (
            f"switcher_sim_{self.task}_{self.robot}_n{self.n_episodes}_s{self.seed}_w{self.workers}.npz"
        )

    def worker_counts(self) -> list[int]:
        base, extra = divmod(self.n_episodes, self.workers)
        return [base + (1 if w < extra else 0) for w in range(self.workers)]


def _generate(args: tuple) -> list[SwitcherEpisode]:
    task, robot, n, seed, ids = args
    from policies.runtime import limit_torch_threads
    from sim.workcell import Workcell

    limit_torch_threads(1)
    with Workcell(task, robot) as workcell:
        if ids is not None:
            return approach_episodes_by_id(workcell, ids)
        return simulated_approach_episodes(
            workcell, n, seed=seed,
            progress=lambda m: print(f"{m} [worker seed {seed}]", flush=True),
        )


def _run(jobs: list[tuple]) -> list[SwitcherEpisode]:
    if len(jobs) == 1:
        return _generate(jobs[0])
    with multiprocessing.get_context("spawn").Pool(len(jobs)) as pool:
        parts = pool.map(_generate, jobs)
    return [e for part in parts for e in part]


def generate_sim_episodes(spec: SimDataSpec) -> list[SwitcherEpisode]:
    """Simulated approaches, `spec.workers` processes in parallel, worker w seeded
    ``spec.seed * 1000 + w``."""
    return _run([
        (spec.task, spec.robot, n, spec.seed * 1000 + w, None)
        for w, n in enumerate(spec.worker_counts()) if n > 0
    ])


def sim_episodes(
    spec: SimDataSpec, progress: Progress | None = None, use_cache: bool = True
) -> list[SwitcherEpisode]:
    """The simulated episodes of `spec`, from the cache when present (written on first use)."""
    path = spec.cache_path()
    if use_cache and path.is_file():
        if progress:
            progress(f"[switcher-data] using cached episodes {path}")
        return load_episodes(path)
    started = time.perf_counter()
    episodes = generate_sim_episodes(spec)
    save_episodes(path, episodes)
    if progress:
        progress(f"[switcher-data] generated {len(episodes)} episodes in "
                 f"{time.perf_counter() - started:.0f} s -> {path}")
    return episodes


def held_out_sim_episodes(
    spec: SimDataSpec, held_out_ids: Sequence[str], progress: Progress | None = None
) -> list[SwitcherEpisode]:
    """The held-out episodes a checkpoint was evaluated on: from the cached episodes if present,
    else simulated again (only those: each attempt is seeded on its own)."""
    path = spec.cache_path()
    wanted = list(held_out_ids)
    if path.is_file():
        by_id = {e.episode_id: e for e in load_episodes(path)}
        if all(i in by_id for i in wanted):
            return [by_id[i] for i in wanted]
    if progress:
        progress(f"[switcher-data] simulating the {len(wanted)} held-out episodes again")
    shares = [wanted[w :: spec.workers] for w in range(spec.workers)]
    return _run([(spec.task, spec.robot, len(ids), 0, ids) for ids in shares if ids])


def held_out_episodes_of(metadata: dict[str, Any], database: Database | None = None,
                         store: ObjectStore | None = None, progress: Progress | None = None
                         ) -> list[SwitcherEpisode]:
    """The held-out episodes a saved switcher was evaluated on, from its metadata: simulated
    again (``trained_on.source == "sim-generator"``) or read back from the recordings in
    `database` + `store` (``"storage"``: the server's, where `tandem collect switcher` wrote)."""
    from policies.errors import DatasetError

    data = metadata.get("trained_on") or {}
    ids = list(metadata.get("held_out_episode_ids") or [])
    if not ids:
        raise DatasetError("the checkpoint's metadata lists no held-out episodes")
    if data.get("source") == "sim-generator":
        spec = SimDataSpec(data["n_episodes"], data["seed"], data["task"], data["robot"],
                           data["workers"])
        return held_out_sim_episodes(spec, ids, progress)
    if data.get("source") == "storage":
        if database is None or store is None:
            raise DatasetError("this switcher was trained on recordings; evaluating it needs the "
                               "database and object store that hold them")
        from policies.switcher.recorded import recorded_switcher_episodes

        try:
            return recorded_switcher_episodes(database, store, task=data.get("task"),
                                              robot=data.get("robot"), episode_ids=ids,
                                              progress=progress)
        except DatasetError as exc:
            # The shipped switcher's recordings do not ship with it: say where they were and
            # how to get a set of one's own, not only that ids are missing.
            raise DatasetError(
                f"{exc}. This switcher was trained on the recordings indexed in "
                f"{data.get('database', 'another database')}; point --database-url and "
                f"--object-store-url at them, or record and train your own (`tandem collect "
                f"switcher`, then `tandem train switcher`)") from exc
    raise DatasetError(f"unknown switcher training data source {data.get('source')!r}")


@dataclass(frozen=True)
class SwitcherTrainResult:
    """One trained variant: where it went and how training and evaluation went."""

    variant: str
    path: str
    version: str
    train_seconds: float
    final_loss: float
    evaluation: dict


def train_and_evaluate(
    episodes: Sequence[SwitcherEpisode],
    variants: Sequence[str] = VARIANTS,
    config: SwitcherTrainConfig | None = None,
    out_dir: Path = CHECKPOINT_DIR,
    data_description: dict | None = None,
    progress: Progress | None = None,
) -> list[SwitcherTrainResult]:
    """Train each variant on the train split, evaluate on the held-out split, save checkpoints
    with the split and metrics in their metadata."""
    config = config or SwitcherTrainConfig()
    train, held_out = split_episodes(episodes)
    if progress:
        progress(f"[switcher] {len(train)} train / {len(held_out)} held-out episodes")
    results = []
    for variant in variants:
        model, report = train_switcher(train, variant, config, progress)  # type: ignore[arg-type]
        evaluation = evaluate_switcher(model, held_out)
        path = checkpoint_path(variant, out_dir)
        version = save_switcher(path, model, {
            "trained_on": data_description or {},
            "train_episodes": len(train),
            "held_out_episode_ids": [e.episode_id for e in held_out],
            "train_report": asdict(report),
            "evaluation": evaluation.as_dict(),
        })
        results.append(SwitcherTrainResult(
            variant, str(path), version, report.seconds, report.epoch_losses[-1],
            evaluation.as_dict(),
        ))
        if progress:
            progress(
                f"[switcher:{variant}] held-out abs frame error {evaluation.abs_frame_error:.2f} "
                f"({evaluation.abs_time_error:.3f} s), saved {path} ({version})"
            )
    return results


def evaluate_checkpoints(
    held_out: Sequence[SwitcherEpisode],
    variants: Sequence[str] = VARIANTS,
    directory: Path = CHECKPOINT_DIR,
) -> list[SwitcherEvaluation]:
    """Table III rows for the saved checkpoints of `variants` on `held_out`."""
    return [
        evaluate_switcher(load_switcher(checkpoint_path(v, directory))[0], held_out)
        for v in variants
    ]
