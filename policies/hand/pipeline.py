"""The hand policy's workflow behind `tandem train hand`: build the hybrid dataset (simulated
force-controller grasps, cached, plus operators' grasps from storage), train, save the
checkpoint with its data and metric in the metadata."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from policies.hand.checkpoint import default_hand_path, save_hand_policy
from policies.hand.dataset import HandDataset, merge
from policies.hand.force_controller import CAGE_GRIP, ForceController, ForceControllerConfig
from policies.hand.sim_episodes import force_controller_dataset
from policies.hand.training import HandTrainConfig, HandTrainReport, train_hand_policy
from sim.assets import TANDEM_DATA_DIR

if TYPE_CHECKING:
    from storage.db import Database
    from storage.objectstore import ObjectStore

Progress = Callable[[str], None]
SIM_FIRST_SEED = 2000
"""Seeds of generated training grasps: apart from the controller's tuning seeds (1000-1999) and
the tactile test's report seeds (5000 on)."""


SIM_CONTROLLERS: dict[str, ForceControllerConfig] = {
    "scripted": ForceControllerConfig(), "cage": CAGE_GRIP}
"""Where the generated trials bring the hand (`sim.scripted.hand_trial.APPROACHES`) and the
force controller's constants for it: the scripted grasp pose with the defaults, and the top
cage grip copilot operators come down with, with `CAGE_GRIP`. Trained on the scripted pose
alone, the policy held the object from the operators' grip on 20 of 42 train trials against
the controller's 34."""


@dataclass(frozen=True)
class SimDataSpec:
    """Which force-controller trials: train-split objects round-robin, consecutive seeds, the
    same plan once per approach."""

    trials: int = 84
    first_seed: int = SIM_FIRST_SEED
    task: str = "pick_place"
    robot: str = "xarm7_ability"
    approaches: tuple[str, ...] = tuple(SIM_CONTROLLERS)

    def plan(self) -> list[tuple[str, int]]:
        """(object id, seed) per trial."""
        from policies.hand.evaluation import tactile_plan

        return tactile_plan("train", self.trials, self.first_seed)

    def cache_path(self, controller: ForceControllerConfig, approach: str = "scripted") -> Path:
        """Where one approach's generated sequences are kept between runs (under the data dir,
        not in git)."""
        version = ForceController(self.robot, controller).version
        tag = "".join(ch if ch.isalnum() or ch in ".=" else "_" for ch in version)
        return TANDEM_DATA_DIR / "data" / (
            f"hand_sim_{self.task}_{self.robot}_n{self.trials}_s{self.first_seed}_{approach}_"
            f"{tag}.npz")


def sim_dataset(spec: SimDataSpec,
                controllers: dict[str, ForceControllerConfig] | None = None,
                use_cache: bool = True, progress: Progress | None = None) -> HandDataset:
    """The force-controller half of the dataset, every approach's trials (with that approach's
    constants, default `SIM_CONTROLLERS`), each generated or read from its cache."""
    parts = []
    for approach in spec.approaches:
        controller = (controllers or SIM_CONTROLLERS).get(approach, ForceControllerConfig())
        path = spec.cache_path(controller, approach)
        if use_cache and path.is_file():
            if progress is not None:
                progress(f"[hand] force-controller grasps ({approach}) from the cache {path}")
            parts.append(HandDataset.load(path))
            continue
        plan = spec.plan()
        dataset = force_controller_dataset([o for o, _ in plan], [s for _, s in plan],
                                           controller, spec.robot, spec.task, progress,
                                           approach=approach)
        dataset.save(path)
        parts.append(dataset)
    return parts[0] if len(parts) == 1 else merge(parts)


def stored_dataset(database: Database, object_store: ObjectStore, robot: str, task: str,
                   modes: tuple[str, ...], progress: Progress | None = None) -> HandDataset:
    """The operator half, from the storage given."""
    from policies.hand.recorded import recorded_hand_dataset

    return recorded_hand_dataset(database, object_store, robot, task, modes, progress=progress)


@dataclass(frozen=True)
class HandTrainResult:
    """Where the checkpoint went and how training went."""

    path: str
    version: str
    data: dict[str, dict[str, int]]  # per source: sequences, steps
    report: HandTrainReport


def train_and_save(parts: list[HandDataset], config: HandTrainConfig | None = None,
                   out: Path | None = None, robot: str = "xarm7_ability",
                   progress: Progress | None = None) -> HandTrainResult:
    """Train on every part together; write the checkpoint (default: the shipped path)."""
    config = config or HandTrainConfig()
    dataset = merge(parts)
    summary = dataset.summary()
    if progress is not None:
        sizes = ", ".join(f"{k}: {v['sequences']} grasps / {v['steps']} steps"
                          for k, v in summary.items())
        progress(f"[hand] hybrid dataset: {sizes}")
    started = time.perf_counter()
    model, report = train_hand_policy(dataset, config, robot, progress)
    path = out or default_hand_path()
    metadata: dict[str, Any] = {
        "trained_on": dataset.metadata, "data": summary, "train_report": asdict(report),
        "held_out_rms_rad": report.held_out_rms, "train_seconds": time.perf_counter() - started,
    }
    version = save_hand_policy(path, model, metadata)
    if progress is not None:
        progress(f"[hand] saved {path} ({version})")
    return HandTrainResult(str(path), version, summary, report)
