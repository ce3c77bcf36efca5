"""A copilot session's hand policy: the learned one from its checkpoint, or the force controller;
a missing checkpoint, one for another robot, or a robot without a dexterous hand is refused
with a message that names the file and how to make it."""

from __future__ import annotations

from pathlib import Path

import pytest

from policies.checkpoints import default_checkpoint_path
from policies.hand.checkpoint import save_hand_policy
from policies.hand.force_controller import ForceController
from policies.hand.learned import LearnedHandPolicy
from policies.hand.model import HandGRU
from server.policies.versions import shipped_label
from server.worker.assist.loading import PolicyUnavailable
from server.worker.copilot.loading import load_hand_policy


def test_the_learned_policy_is_the_default_and_records_its_label(tmp_path: Path) -> None:
    shipped = load_hand_policy("copilot", "xarm7_ability")
    assert isinstance(shipped.policy, LearnedHandPolicy)
    assert shipped.version == shipped_label("hand", default_checkpoint_path("hand"))
    copy = tmp_path / "hand.pt"
    copy.write_bytes(default_checkpoint_path("hand").read_bytes())
    assert load_hand_policy("copilot", "xarm7_ability", checkpoint=str(copy),
                            label="hand@4").version == "hand@4"
    unlabelled = load_hand_policy("copilot", "xarm7_ability", checkpoint=str(copy))
    assert unlabelled.version.startswith("hand-")  # the file's content hash


def test_a_session_may_choose_the_force_controller() -> None:
    loaded = load_hand_policy("copilot", "xarm7_ability", "force-controller")
    assert isinstance(loaded.policy, ForceController)
    # With the constants for the copilot's open posture (the cage grip), not the scripted pose's.
    assert loaded.version == "force-controller(c=0.1,k=0.05,thumb=1)"


def test_a_missing_checkpoint_names_the_file_and_the_command(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere" / "hand.pt"
    with pytest.raises(PolicyUnavailable) as error:
        load_hand_policy("copilot", "xarm7_ability", checkpoint=str(missing))
    message = str(error.value)
    assert message.startswith("mode 'copilot': ")
    assert str(missing) in message and "`tandem train hand`" in message


def test_a_checkpoint_for_another_robot_names_the_file_and_the_command(tmp_path: Path) -> None:
    other = tmp_path / "hand-other.pt"
    save_hand_policy(other, HandGRU(input_dim=4, output_dim=2, hidden=4, robot="some_robot"))
    with pytest.raises(PolicyUnavailable) as error:
        load_hand_policy("copilot", "xarm7_ability", checkpoint=str(other))
    message = str(error.value)
    assert str(other) in message and "'some_robot'" in message
    assert f"`tandem train hand --robot xarm7_ability --out {other}`" in message


def test_a_robot_without_fingertips_and_an_unknown_policy_are_refused() -> None:
    for policy in ("learned", "force-controller"):
        with pytest.raises(PolicyUnavailable, match="needs a dexterous hand.*'panda'"):
            load_hand_policy("copilot", "panda", policy)
    with pytest.raises(PolicyUnavailable, match="unknown hand policy 'gripper'"):
        load_hand_policy("copilot", "xarm7_ability", "gripper")


def test_a_worker_whose_hand_checkpoint_is_missing_fails_its_build_with_that_message(
        tmp_path: Path) -> None:
    """What the worker reports (`WorkerFatal`) and the session fails with: before any scene."""
    from protocol import Limits
    from server.worker.build import build_mode
    from server.worker.messages import WorkerConfig

    missing = tmp_path / "hand.pt"
    config = WorkerConfig(session_id="s", task="pick_place", robot="xarm7_ability",
                          mode="copilot", seed=0, limits=Limits(), episode_time_limit_s=60.0,
                          recordings_dir=None, hand_checkpoint=str(missing))
    with pytest.raises(PolicyUnavailable, match=f"no hand checkpoint at {missing}; produce one "
                                                "with `tandem train hand`"):
        build_mode(config, None, None)  # type: ignore[arg-type]  # fails before using them
