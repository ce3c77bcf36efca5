"""End-to-end switcher workflow behind `tandem train switcher` and `tandem eval switcher`:
get episodes (simulated operators or storage), split 80/20, train the default model and the
three ablations, save checkpoints, and report Table III on the held-out 20 %."""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from policies.checkpoints import CHECKPOINT_DIR
from policies.errors import DatasetError
from policies.switcher.checkpoint import load_switcher, save_switcher
from policies.switcher.dataset import SwitcherEpisode, load_episodes, save_episodes, split_episodes
from policies.switcher.evaluation import SwitcherEvaluation, evaluate_switcher
from policies.switcher.features import VARIANTS
from policies.switcher.sim_episodes import SimulatedOperator, simulated_approach_episodes
from policies.switcher.training import SwitcherTrainConfig, train_switcher
from sim.assets import TANDEM_DATA_DIR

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
    task, robot, n, seed, split = args
    from policies.runtime import limit_torch_threads
    from sim.workcell import Workcell

    limit_torch_threads(1)
    with Workcell(task, robot) as workcell:
        return simulated_approach_episodes(
            workcell, n, seed=seed, operator=SimulatedOperator(), split=split,
            progress=lambda m: print(f"{m} [worker seed {seed}]", flush=True),
        )


def generate_sim_episodes(
    spec: SimDataSpec, split: str | None = None, counts: Sequence[int] | None = None
) -> list[SwitcherEpisode]:
    """Simulated approaches, `spec.workers` processes in parallel, worker w seeded
    ``spec.seed * 1000 + w``. `split`/`counts` regenerate only one split (per-worker counts)."""
    counts = list(counts) if counts is not None else spec.worker_counts()
    jobs = [(spec.task, spec.robot, n, spec.seed * 1000 + w, split) for w, n in enumerate(counts) if n > 0]
    if len(jobs) == 1:
        return _generate(jobs[0])
    with multiprocessing.get_context("spawn").Pool(len(jobs)) as pool:
        parts = pool.map(_generate, jobs)
    return [e for part in parts for e in part]


def sim_episodes(spec: SimDataSpec, progress: Progress | None = None, use_cache: bool = True) -> list[SwitcherEpisode]:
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
        progress(f"[switcher-data] generated {len(episodes)} episodes in {time.perf_counter() - started:.0f} s -> {path}")
    return episodes


def held_out_sim_episodes(spec: SimDataSpec, held_out_ids: Sequence[str], progress: Progress | None = None) -> list[SwitcherEpisode]:
    """The held-out episodes of `spec`: from the cache if present, else simulated again (only
    those, ~20 % of the cost) and checked against the ids the checkpoint was evaluated on."""
    path = spec.cache_path()
    if path.is_file():
        return split_episodes(load_episodes(path))[1]
    wanted = set(held_out_ids)
    counts = [sum(1 for i in held_out_ids if i.startswith(f"sim-approach-s{spec.seed * 1000 + w}-"))
              for w in range(spec.workers)]
    if progress:
        progress(f"[switcher-data] simulating the {len(wanted)} held-out episodes again")
    episodes = generate_sim_episodes(spec, split="held_out", counts=counts)
    got = {e.episode_id for e in episodes}
    if got != wanted:
        raise DatasetError(
            f"regenerated held-out episodes differ from the checkpoint's ({len(got ^ wanted)} ids); "
            "retrain with `tandem train switcher`"
        )
    return episodes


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
    config: SwitcherTrainConfig = SwitcherTrainConfig(),
    out_dir: Path = CHECKPOINT_DIR,
    data_description: dict | None = None,
    progress: Progress | None = None,
) -> list[SwitcherTrainResult]:
    """Train each variant on the train split, evaluate on the held-out split, save checkpoints
    with the split and metrics in their metadata."""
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
            variant, str(path), version, report.seconds, report.epoch_losses[-1], evaluation.as_dict()
        ))
        if progress:
            progress(
                f"[switcher:{variant}] held-out abs frame error {evaluation.abs_frame_error:.2f} "
                f"({evaluation.abs_time_error:.3f} s), saved {path} ({version})"
            )
    return results


def evaluate_checkpoints(
    held_out: Sequence[SwitcherEpisode], variants: Sequence[str] = VARIANTS, directory: Path = CHECKPOINT_DIR
) -> list[SwitcherEvaluation]:
    """Table III rows for the saved checkpoints of `variants` on `held_out`."""
    return [evaluate_switcher(load_switcher(checkpoint_path(v, directory))[0], held_out) for v in variants]
