"""Fixtures for the export tests: recordings made by the real recorder, the real LeRobot."""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest

from storage.recording import EpisodeRecorder
from storage.recording.step import EpisodeMeta, StepRecord
from storage.recording.synthetic import synthetic_meta, synthetic_step
from tests.fixtures.services import require_module


def _pose(rng: np.random.Generator) -> np.ndarray:
    quat = rng.standard_normal(4)
    return np.concatenate([rng.standard_normal(3), quat / np.linalg.norm(quat)]).astype(np.float32)


def _record(path: Path, steps: int, *, seed: int = 0, episode_id: str = "ep",
            outcome: str = "succeeded", meta: EpisodeMeta | None = None,
            objects: Sequence[str] | None = None,
            sources: Sequence[tuple[str, str]] | None = None,
            points: int | None = 512,
            edit: Callable[[StepRecord], None] | None = None) -> Path:
    """A recording made by the real recorder.

    ``objects``: the step's object names, target first, as a pick_place session records them
    (the target is also named in ``meta.extra["target_object"]``); default the synthetic cube.
    ``sources``: (control_source, trigger) per step, cycled. ``edit`` changes each step last.
    """
    rng = np.random.default_rng(seed)
    meta = meta or synthetic_meta(episode_id)
    if objects is not None:
        meta.extra["target_object"] = objects[0]
    recorder = EpisodeRecorder(path, meta)
    for i in range(steps):
        step = synthetic_step(i, rng, points=points)
        if i % 4 == 3:
            step.policy_proposal = None  # some steps without a proposal
            step.switch_prob = None
        if objects is not None:
            step.object_poses = {name: _pose(rng) for name in objects}
        if sources is not None:
            step.control_source, step.trigger = sources[i % len(sources)]
        if edit is not None:
            edit(step)
        recorder.write(step)
        time.sleep(0.0005)
    recorder.event("control_change", steps // 2, {"to": "policy:grasp"})
    recorder.close(outcome, final_env_state={"actors/cube": np.zeros(13, np.float32)})
    return path


@pytest.fixture
def make_recording(tmp_path: Path) -> Callable[..., Path]:
    """``make_recording(name, steps, **kw)`` records a synthetic episode into ``tmp_path``."""

    def make(name: str, steps: int, **kwargs: object) -> Path:
        return _record(tmp_path / f"{name}.mcap", steps, episode_id=name, **kwargs)

    return make


# Keeps the torch.library handle alive: dropping it would undefine the schemas again.
_TORCHVISION_SCHEMAS: list[object] = []


@pytest.fixture(scope="session")
def lerobot_dataset_class() -> type:
    """The real ``lerobot`` ``LeRobotDataset`` class.

    PyPI only has CUDA builds of torchvision, whose C++ ops cannot load beside the CPU torch we
    pin; torchvision 0.28's import then fails registering fake kernels for two ops it never
    defined. Defining just those two schemas lets the pure-Python torchvision (which LeRobot
    imports for image transforms we do not use) import; calling nms would still fail loudly.
    """
    require_module("lerobot", "lerobot", "scripts/setup.sh installs the lerobot extra")
    import torch

    if not hasattr(torch.ops, "torchvision") or not hasattr(torch.ops.torchvision, "nms"):
        library = torch.library.Library("torchvision", "DEF")
        for schema in ("nms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor",
                       "qnms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor"):
            try:
                library.define(schema)
            except RuntimeError:
                pass  # a real torchvision build already defined it
        _TORCHVISION_SCHEMAS.append(library)
    module = importlib.import_module("lerobot.datasets.lerobot_dataset")
    return module.LeRobotDataset
