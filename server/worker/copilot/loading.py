"""Which hand policy a copilot session runs, loaded once at session start.

The learned hand policy (`policies.hand.learned`) by default, from the checkpoint the server
resolved (`server.policies.PolicyResolver`: the promoted ``hand`` version, else the
shipped ``policies/checkpoints/hand.pt``) with the ``kind@version`` label its steps record; or
the parametric force controller (`policies.hand.force_controller`, eq. 1, with the constants
for the copilot's open posture, `CAGE_GRIP`), which needs no checkpoint and records its
constants as its version.

Whatever goes wrong is a `PolicyUnavailable` whose message names the file and how to make it (a
missing file, or a checkpoint trained for another robot: `policies.hand.checkpoint`), or says
the robot has no dexterous hand: the worker reports it and the session fails to start with it
(`server.sessions.session`), as for the assisted modes' checkpoints.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Final

from policies.checkpoints import default_checkpoint_path
from server.worker.assist.loading import PolicyUnavailable

if TYPE_CHECKING:
    from policies.hand.interface import HandPolicy

LEARNED: Final = "learned"
FORCE_CONTROLLER: Final = "force-controller"
HAND_POLICIES: tuple[str, ...] = (LEARNED, FORCE_CONTROLLER)
"""What a copilot session may run (`WorkerConfig.hand_policy`; the API's ``hand_policy``)."""
HAND_KIND = "hand"


@dataclass(frozen=True)
class LoadedHandPolicy:
    """A hand policy and the version label every step records."""

    policy: HandPolicy
    version: str


def hand_label(path: Path, given: str | None, file_version: str) -> str:
    """The label of the hand checkpoint at `path`: the resolver's, else the shipped file's
    ``hand@shipped+<digest>``, else the file's own content version."""
    if given:
        return given
    if path.resolve() == default_checkpoint_path(HAND_KIND).resolve():
        from server.policies.versions import shipped_label

        return shipped_label(HAND_KIND, path)
    return file_version


def load_hand_policy(mode: str, robot: str, policy: str = LEARNED, *,
                     checkpoint: str | None = None, label: str | None = None
                     ) -> LoadedHandPolicy:
    """The hand policy `policy` of a `mode` session on `robot`; `checkpoint` (learned only):
    its file (None: the shipped one). Raises `PolicyUnavailable`, never a bare policy error."""
    from policies.errors import CheckpointError
    from policies.hand.force_controller import CAGE_GRIP, ForceController
    from sim.errors import SimError
    from sim.robots.fingertips import fingertips

    if policy not in HAND_POLICIES:
        raise PolicyUnavailable(f"mode {mode!r}: unknown hand policy {policy!r}; one of: "
                                f"{', '.join(HAND_POLICIES)}")
    try:
        fingertips(robot)  # first: no checkpoint can make a gripper a dexterous hand
        if policy == FORCE_CONTROLLER:
            controller = ForceController(robot, CAGE_GRIP)
            return LoadedHandPolicy(controller, controller.version)
        from policies.hand.learned import LearnedHandPolicy

        path = Path(checkpoint) if checkpoint else default_checkpoint_path(HAND_KIND)
        learned = LearnedHandPolicy.load(path, robot)
    except SimError as exc:  # no fingertips to sense: not a hand a hand policy can drive
        raise PolicyUnavailable(f"mode {mode!r} needs a dexterous hand: {exc}") from exc
    except CheckpointError as exc:  # names the file and the `tandem train hand` that makes it
        raise PolicyUnavailable(f"mode {mode!r}: {exc}") from exc
    return LoadedHandPolicy(learned, hand_label(path, label, learned.version))
