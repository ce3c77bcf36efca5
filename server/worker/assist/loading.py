"""Which policies an assisted session runs, loaded once at session start.

The grasp policy is required in both assisted modes, the switcher in ``assist-neural``; in
``assist-manual`` a shipped switcher is loaded when present, so its probability is recorded
every step as a label (DAgger) without deciding anything. Paths default to the shipped
checkpoints (`policies.checkpoints.default_checkpoint_path`); a `WorkerConfig` names others
when the server resolved the promoted version from the policy index
(`server.policies.PolicyResolver`), together with the ``kind@version`` label every step
records. Without a label a shipped checkpoint records ``kind@shipped+<sha256[:8]>`` and any
other file its content hash (``kind-<sha256[:12]>``), so a recording always names the exact
model.

``autonomy`` loads the grasp policy alone, when it can (a correcting operator may hand it the
grasp); a session without it runs, and its grasp requests fail with the reason.

`missing_checkpoints` names missing files and the command that makes them; the REST API refuses
a session whose policies cannot load before it spawns a worker (through the resolver, which
also checks that each file reads as a checkpoint of its kind), so it fails with a message
instead of after start-up.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from policies.checkpoints import default_checkpoint_path
from server.arbiter import TASK_POLICY_MODES
from server.errors import ServerError

if TYPE_CHECKING:
    from server.worker.assist.controller import AssistController
    from sim.robots.specs import RobotSpec

GRASP_ROBOTS = ("xarm7_ability",)
"""Robots the grasp policy is trained for (the Ability hand's geometry)."""


class PolicyUnavailable(ServerError):
    """An assisted mode's checkpoint is missing or unreadable (HTTP 503)."""


@dataclass(frozen=True)
class AssistCheckpoints:
    grasp: Path
    switcher: Path | None  # None: no switcher in this session


def checkpoints_for(mode: str, grasp: str | None = None, switcher: str | None = None
                    ) -> AssistCheckpoints:
    grasp_path = Path(grasp) if grasp else default_checkpoint_path("grasp")
    switcher_path = Path(switcher) if switcher else default_checkpoint_path("switcher")
    if mode in TASK_POLICY_MODES or (mode == "assist-manual" and not switcher_path.is_file()):
        # A correction's grasp (autonomy) is asked for by the operator: no switcher.
        return AssistCheckpoints(grasp_path, None)
    return AssistCheckpoints(grasp_path, switcher_path)


def missing_checkpoints(mode: str, grasp: str | None = None, switcher: str | None = None
                        ) -> str | None:
    """A message naming the missing checkpoint files of `mode` and how to make them, or None."""
    wanted = checkpoints_for(mode, grasp, switcher)
    missing = [(kind, path) for kind, path in (("grasp", wanted.grasp),
                                               ("switcher", wanted.switcher))
               if path is not None and not path.is_file()]
    if not missing:
        return None
    names = ", ".join(f"{kind} checkpoint {path}" for kind, path in missing)
    commands = " and ".join(f"`tandem train {kind}`" for kind, _ in missing)
    return f"mode {mode!r} needs the {names}, which does not exist; produce it with {commands}"


def _label(kind: str, path: Path, given: str | None, file_version: str) -> str:
    if given:
        return given
    if path.resolve() == default_checkpoint_path(kind).resolve():
        from server.policies.versions import shipped_label

        return shipped_label(kind, path)
    return file_version


def load_assist_controller(mode: str, spec: RobotSpec, grasp: str | None = None,
                           switcher: str | None = None, *, grasp_label: str | None = None,
                           switcher_label: str | None = None,
                           switch_threshold: float | None = None) -> AssistController:
    """The assisted-mode controller of a session, with its checkpoints loaded; its
    `policy_version` / `switcher_version` are the labels given (see the module docstring).
    `switch_threshold`: the switcher's hand-over threshold (None: the detector's default).

    Raises `PolicyUnavailable` (never a bare policy error) when a checkpoint is missing or
    unreadable, or the robot has no grasp policy."""
    from policies.errors import CheckpointError
    from policies.grasp.policy import GraspPolicy
    from policies.switcher.detector import DEFAULT_THRESHOLD, SwitchDetector
    from server.worker.assist.controller import AssistController
    from server.worker.assist.planner import CvaeGraspPlanner

    if spec.name not in GRASP_ROBOTS:
        raise PolicyUnavailable(f"mode {mode!r} needs a grasp policy for robot {spec.name!r}; "
                                f"one exists for: {', '.join(GRASP_ROBOTS)}")
    message = missing_checkpoints(mode, grasp, switcher)
    if message is not None:
        raise PolicyUnavailable(message)
    paths = checkpoints_for(mode, grasp, switcher)
    try:
        planner = CvaeGraspPlanner(GraspPolicy.load(paths.grasp, robot=spec.name))
        detector = None
        if paths.switcher is not None:
            threshold = DEFAULT_THRESHOLD if switch_threshold is None else switch_threshold
            detector = SwitchDetector.load(paths.switcher, threshold)
    except CheckpointError as exc:
        raise PolicyUnavailable(f"mode {mode!r}: {exc}") from exc
    planner.version = _label("grasp", paths.grasp, grasp_label, planner.version)
    if detector is not None and paths.switcher is not None:
        detector.version = _label("switcher", paths.switcher, switcher_label, detector.version)
    return AssistController(spec, planner, detector)
