"""Grasp synthesis: sample hand poses around objects, lift-test each in simulation, keep the ones
that lift.

Sampling uses privileged knowledge the run-time policy never has (the object's true pose and
mesh): that is what makes the search efficient. What is *kept* is only what the policy will see
at run time — the camera's cloud of the object before the grasp — and the grasp that worked.

Two families of grasps are sampled (`SynthesisConfig.top_fraction` sets the mix):

Top cage grasps (`sample_top_grasp`, the default family): the palm comes down over the object,
pitched so the fingers point forward and down, the thumb opposed like a post on the object's near
side; closing flexes the fingers only about 1 rad, so the fingertips cage the object's far side
against the thumb instead of curling into a fist above it. Measured with privileged poses on the
train objects (`GraspExecutor` with closed-loop arrival): with a pitch of ~0.8 rad it lifted
capsules, convex hulls, a sphere and a superellipsoid 46/46 times, but tall objects (7.5-8 cm)
only 2/16; with a pitch of ~0.15 rad it lifted the tall box, can and hex prism and the low sphere
and superellipsoid 60/60, capsules 0/10. So the pitch is spread over both, and the fingers'
heading follows the footprint's minor axis (the fingers wrap the narrow side), with jitter.
The side power grasps below lifted 20 % of their tests and almost never a round object.

Side power grasps (`sample_grasp`, the family `sim.scripted.grasps` uses: palm facing the object
from the robot's side, fingers wrapping its far side, thumb opposed like a post), with every
parameter spread around it:
- approach: the palm normal's azimuth around the robot-to-object direction, and its tilt down;
- wrist roll: fingers to the left (thumb down) or to the right (thumb up), tilted below the
  horizontal;
- standoff: the palm's inner face a gap from the object's surface, the object's side a distance
  past the thumb along the fingers, an offset across the palm;
- finger closure: finger flexion (with per-finger jitter), thumb opposition, thumb flexion.
Grasps whose open fingertips would touch the table are raised.

Each sample is first checked cheaply (table clearance of grasp and pre-grasp, converged IK for
both), then the arm is placed at the pre-grasp (a kinematic set, to save the transit time) and
the real approach -> close -> lift runs in the physics (`GraspExecutor`). Once a grasp lifted an
object at a placement, some further trials there perturb a grasp that worked: the grasps that
work form small regions, and their neighbourhoods are what the CVAE needs to learn. Every lift
test is kept with its outcome: the CVAE learns the successes, the grasp scorer
(`policies.grasp.scorer`) successes and failures.
"""

from __future__ import annotations

import sys
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from policies.geometry import pose7_to_matrix
from policies.grasp.dataset import GraspDataset
from policies.grasp.executor import ExecutorConfig, GraspExecutor
from policies.grasp.hand_geometry import PALM_SURFACE_Y
from policies.grasp.hand_pose import HandPose
from policies.grasp.reach import ReachConfig, settle_with_arm_ik, table_clear
from policies.grasp.scene import reset_for_grasping

if TYPE_CHECKING:
    from sim.workcell import Workcell

Progress = Callable[[str], None]


@dataclass(frozen=True)
class GraspSampleSpace:
    """Ranges hand poses are drawn from (metres, radians)."""

    azimuth: float = np.radians(35)  # palm normal, either side of the robot-to-object direction
    normal_tilt: tuple[float, float] = (-0.1, 0.35)  # palm normal below horizontal
    fingers_left: float = 0.75  # share of grasps with the fingers to the left (thumb down)
    finger_tilt: tuple[float, float] = (0.0, 0.6)  # fingers below horizontal
    gap: tuple[float, float] = (0.0, 0.012)  # palm face to object surface
    past_thumb: tuple[float, float] = (0.07, 0.1)  # along the fingers to the object's near side
    across: tuple[float, float] = (-0.02, 0.005)  # object centre across the palm
    # The lowest open fingertip above the table: a fingertip that touches the table drags along
    # it during the approach and twists the hand off its path.
    min_fingertip_height: float = -0.004
    finger_flexion: tuple[float, float] = (1.35, 1.85)
    finger_jitter: float = 0.08
    thumb_rotation: tuple[float, float] = (-2.0, -1.6)
    thumb_flexion: tuple[float, float] = (0.1, 0.6)


@dataclass(frozen=True)
class TopGraspSampleSpace:
    """Ranges of the top cage grasp (metres, radians), see the module docstring."""

    heading_jitter: float = 0.35  # fingers' heading around the footprint's minor axis
    radial_share: float = 0.25  # share of grasps heading along the robot-to-object line instead
    pitch: tuple[float, float] = (0.05, 0.95)  # fingers below horizontal
    across: tuple[float, float] = (-0.014, 0.0)  # object centre across the palm (thumb at -x)
    gap: tuple[float, float] = (0.0, 0.007)  # palm face above the object's top
    along: tuple[float, float] = (0.095, 0.112)  # object centre along the fingers
    finger_flexion: tuple[float, float] = (0.88, 1.12)
    finger_jitter: float = 0.04
    thumb_rotation: tuple[float, float] = (-1.9, -1.7)
    thumb_flexion: tuple[float, float] = (0.3, 0.6)


@dataclass(frozen=True)
class Perturbation:
    """Size of the local steps taken around a grasp that lifted."""

    position: float = 0.004  # m, per axis
    rotation: float = np.radians(5)  # rad, about a random axis
    fingers: float = 0.08  # rad, per joint


# The plan the lift tests execute: longer segments than a session's (`ExecutorConfig`'s
# defaults, cut in f81274a to shorten hand-overs) and a closed-loop hold at the approach's end
# too. A grasp that lifts under it is a steadier label. Measured on held-out objects (Table II,
# docs/benchmarks-history.md, "The lift tests' plan"): with 49 objects, checkpoints that learnt from
# these lift tests lifted 526/559 shared and 542/560 autonomous trials on seeds 0-15; with the
# session's plan, 505/559 and 531/560. The session still executes its own, shorter plan.
LIFT_TEST_PLAN = replace(
    ExecutorConfig(), settle_steps=4, pregrasp_settle_steps=16, approach_steps=16, close_steps=22,
    lift_steps=22, hold_steps=4, arrival_phases=("transit", "approach"),
)


@dataclass(frozen=True)
class SynthesisConfig:
    """How many objects, placements and grasp trials a run makes."""

    placements_per_object: int = 4
    trials_per_placement: int = 24
    extra_objects_per_family: int = 4
    """Synthesis objects (`sim.objects.synthesis_objects`) per family, over the train split's
    (4: 49 objects, what the shipped checkpoint learnt from)."""
    exploit_fraction: float = 0.5  # share of trials spent next to grasps that already lifted
    top_fraction: float = 1.0  # share of fresh samples from the top family (else side)
    perturbation: Perturbation = field(default_factory=Perturbation)
    n_points: int = 256
    seed: int = 0
    task: str = "pick_place"
    space: GraspSampleSpace = field(default_factory=GraspSampleSpace)
    top_space: TopGraspSampleSpace = field(default_factory=TopGraspSampleSpace)
    reach: ReachConfig = field(default_factory=ReachConfig)
    executor: ExecutorConfig = LIFT_TEST_PLAN


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _perpendicular_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = _unit(np.cross(n, helper))
    return u, np.cross(n, u)


_OPEN_FINGERTIPS = (np.array([-0.03, 0.0, 0.173]), np.array([0.034, 0.0, 0.168]))  # palm frame


def sample_grasp(
    rng: np.random.Generator,
    object_pose: np.ndarray,
    object_vertices: np.ndarray,
    space: GraspSampleSpace = GraspSampleSpace(),
) -> HandPose:
    """One hand pose around an object at 4x4 `object_pose` whose mesh vertices (V, 3) are given
    in the same (base) frame (the robot base, +z up)."""
    centre = object_pose[:3, 3]
    azimuth = np.arctan2(centre[1], centre[0]) + rng.uniform(-space.azimuth, space.azimuth)
    tilt = rng.uniform(*space.normal_tilt)
    normal = np.array(
        [np.cos(tilt) * np.cos(azimuth), np.cos(tilt) * np.sin(azimuth), -np.sin(tilt)])
    side = 1.0 if rng.random() < space.fingers_left else -1.0
    horizontal = np.cross([0.0, 0.0, 1.0], normal)  # left of the palm normal
    horizontal = side * horizontal / np.linalg.norm(horizontal)
    down = np.cross(horizontal, normal) * side  # completes a frame; points down-ish
    down = down if down[2] < 0 else -down
    finger_tilt = rng.uniform(*space.finger_tilt)
    fingers_dir = np.cos(finger_tilt) * horizontal + np.sin(finger_tilt) * down
    fingers_dir -= (fingers_dir @ normal) * normal
    fingers_dir /= np.linalg.norm(fingers_dir)
    rotation = np.stack([np.cross(normal, fingers_dir), normal, fingers_dir], axis=1)
    offsets = centre - object_vertices
    towards_palm = float(np.max(offsets @ normal))  # object surface facing the palm
    towards_wrist = float(np.max(offsets @ fingers_dir))  # object side facing the thumb
    grasp_point = np.array(
        [
            rng.uniform(*space.across),
            PALM_SURFACE_Y + towards_palm + rng.uniform(*space.gap),
            towards_wrist + rng.uniform(*space.past_thumb),
        ]
    )
    position = centre - rotation @ grasp_point
    lowest_tip = min(float((position + rotation @ tip)[2]) for tip in _OPEN_FINGERTIPS)
    position[2] += max(0.0, space.min_fingertip_height - lowest_tip)
    wrist = np.eye(4)
    wrist[:3, :3] = rotation
    wrist[:3, 3] = position
    flexion = rng.uniform(*space.finger_flexion)
    four = np.clip(flexion + rng.normal(0.0, space.finger_jitter, 4), 0.0, 2.0943951)
    # Ability action order: thumb_q1, index, middle, ring, pinky, thumb_q2.
    fingers = np.array(
        [rng.uniform(*space.thumb_rotation), *four, rng.uniform(*space.thumb_flexion)]
    )
    return HandPose(wrist, fingers)


# Palm down, fingers along +x: columns x_palm = -y, y_palm (normal) = -z, z_palm (fingers) = +x.
_PALM_DOWN_FINGERS_FORWARD = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def _footprint_minor_heading(vertices: np.ndarray, towards: float) -> float:
    """Heading (rad, base frame) of the footprint's minor axis, the sign nearest `towards`."""
    xy = vertices[:, :2] - vertices[:, :2].mean(axis=0)
    _, vectors = np.linalg.eigh(xy.T @ xy)
    heading = float(np.arctan2(vectors[1, 0], vectors[0, 0]))
    return towards + (heading - towards + np.pi / 2) % np.pi - np.pi / 2


def sample_top_grasp(
    rng: np.random.Generator,
    object_pose: np.ndarray,
    object_vertices: np.ndarray,
    space: TopGraspSampleSpace = TopGraspSampleSpace(),
) -> HandPose:
    """One top cage grasp of an object at 4x4 `object_pose` with mesh vertices (V, 3) in the
    base frame (see the module docstring)."""
    from scipy.spatial.transform import Rotation

    centre = object_pose[:3, 3]
    radial = float(np.arctan2(centre[1], centre[0]))
    base = (radial if rng.random() < space.radial_share
            else _footprint_minor_heading(object_vertices, radial))
    heading = base + rng.uniform(-space.heading_jitter, space.heading_jitter)
    pitch = rng.uniform(*space.pitch)
    rotation = (
        Rotation.from_euler("ZY", [heading, pitch]).as_matrix() @ _PALM_DOWN_FINGERS_FORWARD
    )
    normal = rotation[:, 1]
    towards_palm = float(np.max((centre - object_vertices) @ normal))  # the object's top side
    grasp_point = np.array(
        [
            rng.uniform(*space.across),
            PALM_SURFACE_Y + towards_palm + rng.uniform(*space.gap),
            rng.uniform(*space.along),
        ]
    )
    wrist = np.eye(4)
    wrist[:3, :3] = rotation
    wrist[:3, 3] = centre - rotation @ grasp_point
    flexion = rng.uniform(*space.finger_flexion)
    four = np.clip(flexion + rng.normal(0.0, space.finger_jitter, 4), 0.0, 2.0943951)
    fingers = np.array(
        [rng.uniform(*space.thumb_rotation), *four, rng.uniform(*space.thumb_flexion)]
    )
    return HandPose(wrist, fingers)


def perturb_grasp(
    rng: np.random.Generator,
    grasp: HandPose,
    size: Perturbation = Perturbation(),
    finger_limits: tuple[np.ndarray, np.ndarray] | None = None,
) -> HandPose:
    """A grasp next to `grasp`: small random offsets of palm position, orientation, fingers
    (clipped to `finger_limits` (lower, upper) when given)."""
    from scipy.spatial.transform import Rotation

    wrist = grasp.wrist.copy()
    wrist[:3, 3] += rng.normal(0.0, size.position, 3)
    axis = rng.normal(size=3)
    tilt = Rotation.from_rotvec(axis / np.linalg.norm(axis) * rng.normal(0.0, size.rotation))
    wrist[:3, :3] = tilt.as_matrix() @ wrist[:3, :3]
    fingers = grasp.fingers + rng.normal(0.0, size.fingers, grasp.fingers.shape)
    if finger_limits is not None:
        fingers = np.clip(fingers, *finger_limits)
    return HandPose(wrist, fingers)


def workcell_points(
    workcell: Workcell, state: dict, n: int, rng: np.random.Generator
) -> np.ndarray:
    """The camera's cloud of the target in the scene `state` (restored first)."""
    workcell.restore_state(state)
    return workcell.object_points(n, rng=rng)


def place_robot(workcell: Workcell, arm_q: np.ndarray, hand_q: np.ndarray) -> None:
    """Set the robot's joints kinematically (zero velocity) and hold them: a shortcut that
    replaces a transit the lift test does not need to simulate."""
    import torch

    from sim.robots.agents import full_qpos

    env = workcell.env
    names = [j.name for j in env.agent.robot.get_active_joints()]
    qpos = full_qpos(workcell.spec, names, np.concatenate([arm_q, hand_q]))
    env.agent.reset(torch.from_numpy(qpos)[None])
    workcell.step(np.concatenate([arm_q, hand_q]))


@dataclass
class SynthesisReport:
    """Counts and timing of a synthesis run."""

    objects: list[str] = field(default_factory=list)
    samples: int = 0
    rejected: Counter = field(default_factory=Counter)  # reason -> count, before simulation
    lift_tests: int = 0
    successes: int = 0
    successes_per_object: dict[str, int] = field(default_factory=dict)
    tests_per_object: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0

    def as_dict(self) -> dict:
        """Plain data, for dataset metadata and JSON output."""
        out = asdict(self)
        out["rejected"] = dict(self.rejected)
        return out


def lift_test(
    workcell: Workcell,
    executor: GraspExecutor,
    grasp: HandPose,
    reach: ReachConfig,
    rest_q: np.ndarray,
) -> tuple[bool, str]:
    """Check one grasp: cheap filters, then approach -> close -> lift from its pre-grasp.
    Returns (lifted, reason)."""
    pregrasp = grasp.pregrasp(executor.config.standoff)
    thumb = executor.thumb_q(grasp.fingers)
    if not table_clear(np.stack([grasp.wrist, pregrasp]), thumb, reach).all():
        return False, "table"
    pre = settle_with_arm_ik(executor.ik, pregrasp, rest_q, executor.dt, reach)
    if not pre.converged:
        return False, "ik_pregrasp"
    final = settle_with_arm_ik(executor.ik, grasp.wrist, pre.q, executor.dt, reach)
    if not final.converged:
        return False, "ik_grasp"
    place_robot(workcell, pre.q, executor.preshape(grasp.fingers))
    outcome = executor.execute(grasp, from_pregrasp=True)
    return outcome.success, outcome.reason


def synthesize(
    workcell: Workcell,
    object_ids: Sequence[str],
    config: SynthesisConfig = SynthesisConfig(),
    progress: Progress | None = None,
) -> tuple[GraspDataset, SynthesisReport]:
    """Run the sample -> filter -> lift-test loop over `object_ids` in `workcell`."""
    from sim.objects import get_object
    from sim.objects.meshes import object_mesh

    started = time.perf_counter()
    report = SynthesisReport(objects=list(object_ids))
    executor = GraspExecutor(workcell, config=config.executor)
    rest_q = np.asarray(workcell.spec.rest_arm_q, dtype=np.float64)
    limits = (np.asarray(workcell.spec.hand_lower), np.asarray(workcell.spec.hand_upper))
    rows: dict[str, list] = {
        "points": [], "wrists": [], "fingers": [], "object_ids": [], "lifted": [],
    }
    for index, object_id in enumerate(object_ids):
        vertices_local = np.asarray(object_mesh(get_object(object_id)).vertices)
        successes = tests = 0
        for placement in range(config.placements_per_object):
            seed = config.seed * 1_000_003 + index * 1009 + placement
            rng = np.random.default_rng([config.seed, index, placement])
            obs = reset_for_grasping(workcell, seed, object_id)
            initial = workcell.save_state()
            points = workcell.object_points(config.n_points, rng=rng)
            object_pose = pose7_to_matrix(obs.objects[obs.target_object])
            vertices = vertices_local @ object_pose[:3, :3].T + object_pose[:3, 3]
            found: list[HandPose] = []
            kept_here = 0
            for _ in range(config.trials_per_placement):
                # Once a grasp lifted this object here, most trials look next to it: the grasps
                # that work form small regions, and their neighbours are what the CVAE needs.
                if found and rng.random() < config.exploit_fraction:
                    grasp = perturb_grasp(
                        rng, found[int(rng.integers(len(found)))], config.perturbation, limits
                    )
                elif rng.random() < config.top_fraction:
                    grasp = sample_top_grasp(rng, object_pose, vertices, config.top_space)
                else:
                    grasp = sample_grasp(rng, object_pose, vertices, config.space)
                report.samples += 1
                workcell.restore_state(initial)
                lifted, reason = lift_test(workcell, executor, grasp, config.reach, rest_q)
                if reason in ("table", "ik_pregrasp", "ik_grasp"):
                    report.rejected[reason] += 1
                    continue
                tests += 1
                kept_here += 1
                if lifted:
                    successes += 1
                    found.append(grasp)
                # A fresh draw of the camera's noise and resampling for every kept test.
                rows["points"].append(
                    points if kept_here == 1
                    else workcell_points(workcell, initial, config.n_points, rng)
                )
                rows["wrists"].append(grasp.wrist)
                rows["fingers"].append(grasp.fingers)
                rows["object_ids"].append(object_id)
                rows["lifted"].append(bool(lifted))
        report.lift_tests += tests
        report.successes += successes
        report.successes_per_object[object_id] = successes
        report.tests_per_object[object_id] = tests
        if progress is not None:
            progress(
                f"[synthesis] {index + 1}/{len(object_ids)} {object_id}: "
                f"{successes}/{tests} lifted ({time.perf_counter() - started:.0f} s)"
            )
    report.seconds = time.perf_counter() - started
    n_fingers = len(workcell.spec.hand_joint_names)
    dataset = GraspDataset(
        np.asarray(rows["points"], dtype=np.float32).reshape(-1, config.n_points, 3),
        np.asarray(rows["wrists"], dtype=np.float64).reshape(-1, 4, 4),
        np.asarray(rows["fingers"], dtype=np.float64).reshape(-1, n_fingers),
        np.asarray(rows["object_ids"], dtype=str),
        {"synthesis": report.as_dict(), "config": asdict(config)},
        np.asarray(rows["lifted"], dtype=bool),
    )
    return dataset, report


def _synthesis_worker(args: tuple) -> GraspDataset:
    task, robot, object_ids, config = args
    from policies.runtime import limit_torch_threads
    from sim.workcell import Workcell

    limit_torch_threads(1)
    with Workcell(task, robot) as workcell:
        # Progress is diagnostics: on stderr, so a `--json` summary on stdout stays parseable.
        dataset, _ = synthesize(workcell, object_ids, config,
                                progress=lambda m: print(m, file=sys.stderr, flush=True))
    return dataset


def synthesize_in_workers(
    object_ids: Sequence[str],
    config: SynthesisConfig = SynthesisConfig(),
    robot: str = "xarm7_ability",
    workers: int = 2,
) -> GraspDataset:
    """`synthesize` with the objects dealt round-robin to `workers` processes (one simulator
    each); every worker prints its own progress (on stderr). Returns the merged dataset; its
    metadata sums the workers' reports."""
    import multiprocessing

    from policies.grasp.dataset import concatenate

    shares = [list(object_ids[i::workers]) for i in range(workers)]
    shares = [share for share in shares if share]
    jobs = [(config.task, robot, share, config) for share in shares]
    context = multiprocessing.get_context("spawn")  # no forked PhysX/torch state
    with context.Pool(len(jobs)) as pool:
        parts = pool.map(_synthesis_worker, jobs)
    merged = concatenate(parts)
    reports = [p.metadata["synthesis"] for p in parts]
    total: dict = {
        "objects": [o for r in reports for o in r["objects"]],
        "samples": sum(r["samples"] for r in reports),
        "lift_tests": sum(r["lift_tests"] for r in reports),
        "successes": sum(r["successes"] for r in reports),
        "rejected": dict(sum((Counter(r["rejected"]) for r in reports), Counter())),
        "successes_per_object": {
            k: v for r in reports for k, v in r["successes_per_object"].items()
        },
        "tests_per_object": {k: v for r in reports for k, v in r["tests_per_object"].items()},
        "worker_seconds": [r["seconds"] for r in reports],
        "workers": len(jobs),
    }
    merged.metadata.update({"synthesis": total, "config": parts[0].metadata["config"]})
    return merged
