"""``tandem bench modules``: per-call latency of each module on the control path.

Measured, each call timed on its own with `time.perf_counter` after a warm-up, reporting median
and 99th percentile in milliseconds:

- ``ik_step``: one `ArmIK.step` per robot, closed loop (the output joints feed the next call) on
  a target circling 5 cm around the rest pose while turning ±15° — a moving target, as in teleop.
- ``retarget_step``: one `HandRetargeter.retarget` on a synthetic hand that opens and closes while
  its wrist moves, for the numpy objective Tandem uses and dex-retargeting's torch one.
- ``sim_step``: one `Workcell.step` (one control period of physics) per task and robot, the arm
  swaying around its rest pose and the hand opening and closing.
- ``object_points``: `Workcell.object_points(512)` (geometric source: mesh sampling, camera
  visibility mask, depth noise) per task.

Targets are Neural Teleop's Table V (IK 0.21 ms, retargeting 1.41 ms per call). Python's garbage
collector stays on: the control loop runs with it too, and it shows in p99.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

IK_TARGET_MS = 0.21
RETARGET_TARGET_MS = 1.41
DEFAULT_REPEATS = 200
WARMUP_CALLS = 10


@dataclass(frozen=True)
class ModuleTiming:
    """Latency of one module in one configuration."""

    module: str
    variant: str
    calls: int
    median_ms: float
    p99_ms: float
    target_ms: float | None = None

    @property
    def meets_target(self) -> bool | None:
        """Whether the median is within the target (None when there is no target)."""
        return None if self.target_ms is None else self.median_ms <= self.target_ms


def time_calls(
    call: Callable[[int], object], repeats: int, warmup: int = WARMUP_CALLS
) -> np.ndarray:
    """Seconds taken by each of `repeats` calls ``call(i)``, after `warmup` untimed calls."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    for i in range(warmup):
        call(i)
    durations = np.empty(repeats)
    for i in range(repeats):
        start = time.perf_counter()
        call(warmup + i)
        durations[i] = time.perf_counter() - start
    return durations


def summarise(
    module: str, variant: str, durations: np.ndarray, target_ms: float | None = None
) -> ModuleTiming:
    """Median and p99 (ms) of per-call `durations` (s)."""
    milliseconds = durations * 1e3
    return ModuleTiming(
        module=module,
        variant=variant,
        calls=int(durations.size),
        median_ms=float(np.median(milliseconds)),
        p99_ms=float(np.percentile(milliseconds, 99)),
        target_ms=target_ms,
    )


def bench_ik(robot: str, repeats: int) -> ModuleTiming:
    """`ArmIK.step` latency for `robot`, tracking a moving 6-DoF target in closed loop."""
    from sim.teleop.ik import ArmIK
    from sim.teleop.transforms import make_pose

    ik = ArmIK.for_robot(robot)
    dt = ik.spec.control_dt
    q = np.asarray(ik.spec.rest_arm_q, dtype=np.float64)
    home = ik.forward(q)
    state = {"q": q}

    def target(i: int) -> np.ndarray:
        phase = 2.0 * np.pi * i * dt / 4.0  # one lap every 4 s
        offset = 0.05 * np.array([np.cos(phase) - 1.0, np.sin(phase), 0.5 * np.sin(2 * phase)])
        angle = np.deg2rad(15.0) * np.sin(phase)
        c, s = np.cos(angle), np.sin(angle)
        yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return make_pose(yaw @ home[:3, :3], home[:3, 3] + offset)

    targets = [target(i) for i in range(repeats + WARMUP_CALLS)]

    def call(i: int) -> None:
        state["q"] = ik.step(state["q"], targets[i], dt)

    return summarise("ik_step", robot, time_calls(call, repeats), IK_TARGET_MS)


def bench_retarget(repeats: int, objective: str = "numpy") -> ModuleTiming:
    """`HandRetargeter.retarget` latency on a synthetic hand that opens, closes and moves."""
    from sim.teleop.retarget import HandRetargeter, RetargetConfig
    from sim.teleop.synthetic_hand import synthetic_hand

    retargeter = HandRetargeter(RetargetConfig(objective=objective))  # type: ignore[arg-type]
    rng = np.random.default_rng(0)
    hands = []
    for i in range(repeats + WARMUP_CALLS):
        closure = 0.5 - 0.5 * np.cos(2.0 * np.pi * i / 40.0)  # open -> fist -> open every 2 s
        angle = 0.3 * np.sin(2.0 * np.pi * i / 60.0)
        c, s = np.cos(angle), np.sin(angle)
        wrist = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        points = synthetic_hand(closure) @ wrist.T + np.array([0.3, 0.0, 1.2])
        hands.append(points + rng.normal(0.0, 0.002, points.shape))  # ~2 mm tracker noise

    def call(i: int) -> None:
        retargeter.retarget(hands[i])

    variant = "numpy objective" if objective == "numpy" else "dex-retargeting torch objective"
    return summarise("retarget_step", variant, time_calls(call, repeats), RETARGET_TARGET_MS)


def bench_workcell(
    task: str, robot: str, sim_repeats: int, point_repeats: int
) -> list[ModuleTiming]:
    """`Workcell.step` latency for (task, robot) and, if `point_repeats`, `object_points`."""
    from sim.teleop.trigger import TriggerMapping
    from sim.workcell import Workcell

    with Workcell(task, robot) as workcell:
        workcell.reset(seed=0)
        spec = workcell.spec
        rest = np.asarray(spec.rest_arm_q, dtype=np.float64)
        trigger = TriggerMapping.for_robot(robot)
        n_arm = len(spec.arm_joint_names)

        def step(i: int) -> None:
            phase = 2.0 * np.pi * i / 40.0
            arm = rest + 0.05 * np.sin(phase + np.arange(n_arm))
            hand = trigger.hand_q(0.5 - 0.5 * np.cos(phase))
            workcell.step(np.concatenate([arm, hand]))

        results = [summarise("sim_step", f"{task}/{robot}", time_calls(step, sim_repeats))]
        if point_repeats:
            rng = np.random.default_rng(0)
            durations = time_calls(lambda i: workcell.object_points(512, rng=rng), point_repeats)
            results.append(summarise("object_points", f"{task} (512 pts)", durations))
    return results


def run_module_benchmark(
    repeats: int = DEFAULT_REPEATS,
    tasks: Sequence[str] | None = None,
    robots: Sequence[str] | None = None,
    sim_repeats: int | None = None,
) -> list[ModuleTiming]:
    """Every module benchmark; `sim_repeats` (default `repeats`) bounds the physics ones."""
    from sim.registry import env_id, list_robots, list_tasks
    from sim.robots.specs import get_robot_spec

    tasks = list(tasks) if tasks is not None else list(list_tasks())
    robots = list(robots) if robots is not None else list(list_robots())
    for task in tasks:
        env_id(task)  # unknown names fail now, not after minutes of measuring
    for robot in robots:
        get_robot_spec(robot)
    sim_repeats = repeats if sim_repeats is None else sim_repeats
    results = [bench_ik(robot, repeats) for robot in robots]
    if any(_has_dexterous_hand(robot) for robot in robots):
        results.append(bench_retarget(repeats, "numpy"))
        results.append(bench_retarget(repeats, "torch"))
    for task in tasks:
        for k, robot in enumerate(robots):
            # Point extraction does not depend on the robot: measure it once per task.
            results.extend(bench_workcell(task, robot, sim_repeats, sim_repeats if k == 0 else 0))
    results.extend(bench_policies(repeats))
    return results


def bench_policies(repeats: int) -> list[ModuleTiming]:
    """Switcher step and 128-sample grasp proposal with the shipped weights (Table V: GPU)."""
    from policies.bench import inference_latency

    return [
        ModuleTiming(f.module, f"weights {f.weights}", f.calls, f.median_ms, f.p99_ms, f.target_ms)
        for f in inference_latency(repeats)
    ]


def machine_info() -> dict[str, Any]:
    """What the figures were measured on."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
    }


def format_table(results: Sequence[ModuleTiming]) -> str:
    """A fixed-width text table of `results`."""
    header = ("module", "variant", "calls", "median ms", "p99 ms", "target ms", "")
    rows = [header]
    for r in results:
        verdict = "" if r.meets_target is None else ("ok" if r.meets_target else "MISSED")
        target = "" if r.target_ms is None else f"{r.target_ms:.2f}"
        rows.append((r.module, r.variant, str(r.calls), f"{r.median_ms:.3f}", f"{r.p99_ms:.3f}",
                     target, verdict))
    widths = [max(len(row[i]) for row in rows) for i in range(len(header))]
    lines = ["  ".join(cell.ljust(widths[i]) if i < 2 else cell.rjust(widths[i])
                       for i, cell in enumerate(row)).rstrip() for row in rows]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def to_json(results: Sequence[ModuleTiming], repeats: int) -> str:
    """The results and the machine as a JSON document."""
    payload = {
        "benchmark": "modules",
        "repeats": repeats,
        "machine": machine_info(),
        "results": [asdict(r) | {"meets_target": r.meets_target} for r in results],
    }
    return json.dumps(payload, indent=2)


def register_subcommand(subparsers: Any) -> None:
    """Add ``tandem bench modules``."""
    parser = subparsers.add_parser(
        "modules",
        help="median/p99 latency of IK, retargeting, sim step and point extraction",
        description="Per-call latency (median, p99) of each module on the control path.",
    )
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument("--repeats", type=_positive_int, default=DEFAULT_REPEATS,
                        help=f"timed calls per module (default {DEFAULT_REPEATS})")
    parser.add_argument("--tasks", nargs="+", metavar="TASK", help="tasks (default: all)")
    parser.add_argument("--robots", nargs="+", metavar="ROBOT", help="robots (default: all)")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from sim.errors import SimError

    try:
        results = run_module_benchmark(args.repeats, args.tasks, args.robots)
    except SimError as exc:
        print(f"tandem bench modules: {exc}", file=sys.stderr)
        return 1
    print(to_json(results, args.repeats) if args.json else format_table(results))
    return 0


def _has_dexterous_hand(robot: str) -> bool:
    from sim.robots.specs import get_robot_spec

    return get_robot_spec(robot).gripper_kind == "ability"


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value
