"""build_runtime is where the heavy work is: the mode's policies and the first scene. The loop's
constructor does none of it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from protocol import Limits
from server.arbiter import UnknownModeError
from server.worker.assist.loading import PolicyUnavailable
from server.worker.build import build_runtime
from server.worker.episode import EpisodeResets
from server.worker.lifecycle import EpisodeLifecycle
from server.worker.messages import WorkerConfig
from server.worker.modes import AssistManualMode, TeleopMode
from server.worker.runtime import SessionRuntime
from server.worker.scene import Scene, SceneNotReset
from server.worker.teleop import TeleopMapper
from sim.workcell import Workcell
from tests.server.worker.session_io import Collector


def config(**overrides: Any) -> WorkerConfig:
    settings: dict[str, Any] = {
        "session_id": "build", "task": "pick_place", "robot": "xarm7_ability", "mode": "teleop",
        "seed": 21, "limits": Limits(), "episode_time_limit_s": 60.0, "recordings_dir": None,
        **overrides}
    return WorkerConfig(**settings)


def mapper(cell: Workcell) -> TeleopMapper:
    return TeleopMapper(cell.spec, 1.0 / cell.control_hz)


def test_the_build_step_resets_the_first_scene_and_picks_the_mode(pick_place: Workcell) -> None:
    from sim.objects.catalog import get_object

    pick_place.reset(0)
    runtime = build_runtime(config(object_split="held_out"), pick_place, mapper(pick_place),
                            Collector())
    assert isinstance(runtime.mode, TeleopMode)
    first = runtime.scene.obs  # episode 0's scene: the session's seed and split
    assert first.step == 0 and get_object(first.target_object).split == "held_out"
    again = pick_place.reset(21, options={"object_split": "held_out"})
    assert again.target_object == first.target_object


def test_the_loop_is_built_from_parts_without_touching_the_simulator(pick_place: Workcell
                                                                     ) -> None:
    scene = Scene(pick_place)
    outlet = Collector()
    settings = config()
    runtime = SessionRuntime(settings, scene, mapper(pick_place),
                             TeleopMode(mapper(pick_place), scene),
                             EpisodeLifecycle(settings, scene, EpisodeResets.of(settings), outlet),
                             outlet)
    with pytest.raises(SceneNotReset):
        runtime.scene.obs  # noqa: B018 - nothing has reset it
    assert outlet.messages == []


def test_an_unknown_mode_fails_the_build_before_anything_loads(pick_place: Workcell) -> None:
    with pytest.raises(UnknownModeError, match="no arbiter for mode 'rewind'"):
        build_runtime(config(mode="rewind"), pick_place, mapper(pick_place), Collector())


def test_autonomy_refuses_a_missing_or_foreign_task_policy_naming_it_and_the_command(
        pick_place: Workcell, tmp_path: Any) -> None:
    missing = tmp_path / "task_pick_place.pt"
    with pytest.raises(PolicyUnavailable, match=f"{missing}.*tandem train policy --task "
                                                "pick_place"):
        build_runtime(config(mode="autonomy", task_checkpoint=str(missing)), pick_place,
                      mapper(pick_place), Collector())
    hand = Path(__file__).parents[3] / "policies" / "checkpoints" / "hand.pt"
    with pytest.raises(PolicyUnavailable, match="tandem train policy --task pick_place"):
        build_runtime(config(mode="autonomy", task_checkpoint=str(hand)), pick_place,
                      mapper(pick_place), Collector())


def test_an_assisted_mode_loads_its_policies_or_says_what_is_missing(pick_place: Workcell,
                                                                     tmp_path: Any) -> None:
    missing = str(tmp_path / "grasp.pt")
    with pytest.raises(PolicyUnavailable, match="tandem train grasp"):
        build_runtime(config(mode="assist-manual", grasp_checkpoint=missing), pick_place,
                      mapper(pick_place), Collector())
    runtime = build_runtime(config(mode="assist-manual"), pick_place, mapper(pick_place),
                            Collector())  # the shipped checkpoints
    assert isinstance(runtime.mode, AssistManualMode)
    assert runtime.mode.assist.policy_version.startswith("grasp@shipped+")
