"""What every Tandem task shares: table scene, robot placement, seeding, success and failure.

A task subclass builds its fixtures and decides where things go; this base class owns the rest:

- the robot stands at `sim.layout.ROBOT_BASE_POSITION` facing +x over a table whose top is z = 0;
- every reset is seeded (an unseeded reset draws a seed, so it is still reproducible from the
  seed it reports in `episode_seed`) and rebuilds the scene, so an episode depends on its seed
  only, never on the episodes before it; the target object is chosen from an object split by
  the seed;
- `evaluate()` computes `success` and a failure reason (`failure_reason`, a string) every step.
  Success is the task's goal condition (`goal_holds()`: the goal pose reached and the scene
  settled) held for `SUCCESS_HOLD_S` in a row, the last step judged on the pose alone; the count
  of steps it has held is task state in `get_state_dict()` (see `TASK_STATE_KEY`), so that
  ManiSkill's replay by env states (`python -m sim.replay --use-env-states`) reaches the recorded
  outcome; why all three are needed is in `evaluate()`;
- `robot_uids` takes a Tandem robot name (`xarm7_ability`) or its agent uid
  (`tandem_xarm7_ability`); either builds Tandem's agent, which `SUPPORTED_ROBOTS` lists;
- an optional depth camera with segmentation (`depth_camera=True`) feeds rendered point clouds;
- the depth camera stays where it is mounted unless a reset asks for ``camera_jitter`` (m): then
  the episode's seed re-mounts it near that spot (see `jittered_camera`), as when a lab moves
  and re-calibrates its camera between sessions.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import sapien
import torch
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils.scene_builder.table import TableSceneBuilder
from mani_skill.utils.structs.actor import Actor
from mani_skill.utils.structs.types import SceneConfig, SimConfig

import sim.assets
import sim.robots.agents  # noqa: F401  (registers Tandem's agents)
from sim.errors import SimError
from sim.layout import ROBOT_BASE_POSITION
from sim.objects.builder import build_object
from sim.objects.catalog import get_object, objects_in_split
from sim.objects.meshes import rest_height
from sim.objects.spec import ObjectSpec
from sim.pointcloud import DEFAULT_CAMERA, CameraSpec, jittered_camera
from sim.robots.agents import full_qpos
from sim.robots.specs import ROBOT_NAMES, RobotSpec, get_robot_spec

AGENT_UIDS: dict[str, str] = {get_robot_spec(n).agent_uid: n for n in ROBOT_NAMES}
DEPTH_CAMERA_NAME = "tandem_depth"
SOLVER_POSITION_ITERATIONS = 25
TASK_STATE_KEY = "task"
"""The group of `get_state_dict()` with the task's own state, beside ManiSkill's ``actors`` and
``articulations``: ``goal_held_steps``, the control steps in a row the goal condition has held
((num_envs, 1) float32, like ManiSkill's state vectors)."""


def robot_spec_for_uid(agent_uid: str) -> RobotSpec:
    """The `RobotSpec` behind a ManiSkill agent uid (or a Tandem robot name)."""
    if agent_uid in AGENT_UIDS:
        return get_robot_spec(AGENT_UIDS[agent_uid])
    return get_robot_spec(agent_uid)


def yaw_quaternion(yaw: float) -> list[float]:
    """wxyz quaternion of a rotation by `yaw` about +z."""
    return [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]


class TandemTaskEnv(BaseEnv):
    """Base of Tandem's tabletop tasks (single env, CPU physics)."""

    # ManiSkill's BaseEnv warns unless the `robot_uids` it is given is in this list; __init__
    # hands it the agent uid whatever name the caller used, so the agent uids are what it sees.
    SUPPORTED_ROBOTS: ClassVar[list[str]] = list(AGENT_UIDS)
    SUPPORTED_REWARD_MODES = ("none", "sparse")

    task_name: ClassVar[str] = ""
    # Families the target object may be drawn from (None: any family of the split).
    target_families: ClassVar[tuple[str, ...] | None] = None

    FELL_BELOW_Z: ClassVar[float] = -0.05  # world z: below the table top means it fell off
    REACH_RADIUS: ClassVar[float] = 0.8  # m from the robot base, in the table plane
    STATIC_LINEAR_SPEED: ClassVar[float] = 0.02  # m/s
    STATIC_ANGULAR_SPEED: ClassVar[float] = 0.5  # rad/s
    # How long the goal condition must hold before the episode succeeds (see evaluate()).
    SUCCESS_HOLD_S: ClassVar[float] = 0.25

    def __init__(
        self,
        *args: Any,
        robot_uids: str = "tandem_xarm7_ability",
        depth_camera: bool = False,
        camera: CameraSpec = DEFAULT_CAMERA,
        object_split: str = "train",
        **kwargs: Any,
    ) -> None:
        self.robot_spec: RobotSpec = robot_spec_for_uid(robot_uids)
        # A Tandem robot name ("xarm7_ability", "panda") is also the uid of one of ManiSkill's own
        # agents; passed on as it is, ManiSkill would build its upstream robot (mimic tendons,
        # other controllers) under Tandem's spec and warn that it is unsupported.
        robot_uids = self.robot_spec.agent_uid
        self.mounted_camera = camera  # where the camera is without jitter
        self.camera_spec = camera  # where it is this episode
        self._with_camera = depth_camera
        self._object_split = object_split
        self._candidates(object_split)  # validate early
        self.target_spec: ObjectSpec = self._candidates(object_split)[0]
        self._unseeded_rng = np.random.default_rng()
        self.episode_seed: int = 0
        self.failure_reason: str | None = None
        self.is_success: bool = False
        self.goal_held_steps: int = 0
        self.goal_held_before_step: int = 0  # goal_held_steps as the last control step began
        self.target: Actor
        super().__init__(*args, robot_uids=robot_uids, **kwargs)

    # ------------------------------------------------------------------ configuration
    @property
    def _default_sim_config(self) -> SimConfig:
        # ManiSkill's default 15 position iterations let grasped objects creep out of the hand;
        # its own guidance is >= 20 for stable grasps.
        return SimConfig(
            sim_freq=int(self.robot_spec.sim_hz),
            control_freq=int(self.robot_spec.control_hz),
            scene_config=SceneConfig(solver_position_iterations=SOLVER_POSITION_ITERATIONS),
        )

    @property
    def _default_sensor_configs(self) -> list[CameraConfig]:
        if not self._with_camera:
            return []
        c = self.camera_spec
        pose = sapien.Pose(p=list(c.eye), q=list(c.look_at_quaternion()))
        return [CameraConfig(DEPTH_CAMERA_NAME, pose, c.width, c.height, c.fov_y, c.near, c.far)]

    @property
    def _default_human_render_camera_configs(self) -> list[CameraConfig]:
        return []

    # ------------------------------------------------------------------ seeding and objects
    def _candidates(self, split: str) -> tuple[ObjectSpec, ...]:
        objects = objects_in_split(split)  # type: ignore[arg-type]
        if self.target_families is not None:
            objects = tuple(o for o in objects if o.shape in self.target_families)
        if not objects:
            raise SimError(f"{self.task_name}: no target objects in split {split!r}")
        return objects

    def _choose_target(self, seed: int, options: dict) -> ObjectSpec:
        if options.get("object_id") is not None:
            spec = get_object(str(options["object_id"]))
            if self.target_families is not None and spec.shape not in self.target_families:
                raise SimError(
                    f"{self.task_name}: object {spec.object_id} is a {spec.shape}; "
                    f"this task takes {', '.join(self.target_families)}"
                )
            return spec
        split = options.get("object_split", self._object_split)
        candidates = self._candidates(split)
        # A stream separate from the episode RNG: the object must not shift object placement.
        rng = np.random.default_rng([seed, 0x0B1EC7])
        return candidates[int(rng.integers(len(candidates)))]

    def _choose_camera(self, seed: int, options: dict) -> CameraSpec:
        jitter = options.get("camera_jitter")
        if jitter is None:
            return self.mounted_camera
        try:
            jitter = float(jitter)
        except (TypeError, ValueError) as exc:
            raise SimError(f"camera_jitter must be a number of metres, got {jitter!r}") from exc
        # Its own stream, so that jitter never moves the object or its placement.
        return jittered_camera(self.mounted_camera, jitter, np.random.default_rng([seed, 0xCA3E7A]))

    def reset(self, seed: int | list[int] | None = None, options: dict | None = None):  # type: ignore[override]
        options = dict(options or {})
        if seed is None:
            seed = int(self._unseeded_rng.integers(2**31))
        elif np.iterable(seed):
            seed = int(next(iter(seed)))  # type: ignore[arg-type]
        self.episode_seed = int(seed)
        self.target_spec = self._choose_target(self.episode_seed, options)
        # Before the rebuild below, which re-creates the rendered camera from `camera_spec`.
        self.camera_spec = self._choose_camera(self.episode_seed, options)
        # Rebuild the physics scene on every reset. PhysX keeps contact and solver caches that
        # outlive teleporting actors back to their initial poses, so without a rebuild the same
        # seed replays differently depending on the previous episode (measured: a scripted
        # grasp that succeeds from a fresh scene flung the object after two earlier episodes).
        # A rebuild costs a few hundred milliseconds, once per episode.
        options["reconfigure"] = True
        return super().reset(seed=self.episode_seed, options=options)

    # ------------------------------------------------------------------ scene
    def _load_agent(self, options: dict) -> None:
        super()._load_agent(options, sapien.Pose(p=list(ROBOT_BASE_POSITION)))

    def _load_scene(self, options: dict) -> None:
        self.table_scene = TableSceneBuilder(self)
        self.table_scene.build()
        self.target = build_object(
            self.scene, self.target_spec, self.target_spec.object_id,
            sapien.Pose(p=[0, 0, rest_height(self.target_spec)]),
        )
        self._load_fixtures()

    def _load_fixtures(self) -> None:
        """Build the task's other actors (box, cube, container...)."""
        raise NotImplementedError

    def _place(self, rng: np.random.Generator) -> None:
        """Put the target and fixtures at their seeded initial poses."""
        raise NotImplementedError

    def _initialize_episode(self, env_idx: torch.Tensor, options: dict) -> None:
        spec = self.robot_spec
        names = [j.name for j in self.agent.robot.get_active_joints()]
        self.agent.reset(torch.from_numpy(full_qpos(spec, names, spec.rest_action))[None])
        self.agent.robot.set_pose(sapien.Pose(p=list(ROBOT_BASE_POSITION)))
        self._place(np.random.default_rng(self.episode_seed))
        self.failure_reason = None
        self.is_success = False
        self.goal_held_steps = 0
        self.goal_held_before_step = 0

    # ------------------------------------------------------------------ frames and queries
    @property
    def base_pose_world(self) -> sapien.Pose:
        """Pose of the robot base frame in the world frame."""
        raw = self.agent.robot.pose.raw_pose[0].cpu().numpy()
        return sapien.Pose(p=raw[:3], q=raw[3:])

    def actor_pose_world(self, actor: Actor) -> sapien.Pose:
        """World pose of `actor` as a `sapien.Pose`."""
        raw = actor.pose.raw_pose[0].cpu().numpy()
        return sapien.Pose(p=raw[:3], q=raw[3:])

    def task_actors(self) -> dict[str, Actor]:
        """Name -> actor of every object the task reports (target first)."""
        return {self.target_spec.object_id: self.target, **self._fixture_actors()}

    def _fixture_actors(self) -> dict[str, Actor]:
        raise NotImplementedError

    def goal_pose_world(self) -> sapien.Pose | None:
        """Where the target should end up (world frame), if the task has one place."""
        return None

    def robot_touches(self, actor: Actor) -> bool:
        """Whether any robot link is in contact with `actor` right now."""
        target = actor._objs[0]
        robot_entities = {link._objs[0].entity for link in self.agent.robot.get_links()}
        for contact in self.scene.px.get_contacts():
            a, b = (body.entity for body in contact.bodies)
            touching = ((a is target and b in robot_entities)
                        or (b is target and a in robot_entities))
            if touching and any(np.linalg.norm(p.impulse) > 1e-6 for p in contact.points):
                return True
        return False

    def is_static(self, actor: Actor) -> bool:
        """Whether `actor` is (nearly) at rest."""
        lin = float(torch.linalg.norm(actor.linear_velocity[0]))
        ang = float(torch.linalg.norm(actor.angular_velocity[0]))
        return lin < self.STATIC_LINEAR_SPEED and ang < self.STATIC_ANGULAR_SPEED

    @staticmethod
    def tilt(pose: sapien.Pose) -> float:
        """Angle (rad) between the pose's local +z and world +z."""
        z_axis = pose.to_transformation_matrix()[:3, 2]
        return float(np.arccos(np.clip(z_axis[2], -1.0, 1.0)))

    # ------------------------------------------------------------------ success and failure
    def _failure(self) -> str | None:
        base = np.asarray(ROBOT_BASE_POSITION)
        for name, actor in self.task_actors().items():
            if actor.px_body_type != "dynamic":
                continue
            p = self.actor_pose_world(actor).p
            role = "object" if actor is self.target else name
            if p[2] < self.FELL_BELOW_Z:
                return f"{role}_fell_off_table"
            if np.linalg.norm(p[:2] - base[:2]) > self.REACH_RADIUS:
                return f"{role}_out_of_reach"
        return self._task_failure()

    def _task_failure(self) -> str | None:
        return None

    def _goal_pose_reached(self) -> bool:
        """Whether the task's objects are where the goal wants them (poses only)."""
        raise NotImplementedError

    def _settled(self) -> bool:
        """Whether the scene is at rest around the goal: the target still and let go. A task
        whose other objects must be still too (a stack's base) extends it."""
        return self.is_static(self.target) and not self.robot_touches(self.target)

    def goal_holds(self) -> bool:
        """The goal condition: the goal pose reached and the scene settled around it."""
        return self._goal_pose_reached() and self._settled()

    @property
    def success_hold_steps(self) -> int:
        """Control steps in a row the goal condition must hold for `success`."""
        return max(1, round(self.SUCCESS_HOLD_S * self.control_freq))

    def _after_control_step(self) -> None:
        super()._after_control_step()
        # Counted here, once per control step, not in evaluate(), which ManiSkill also calls on
        # reset and Workcell.restore_state calls after a rewind.
        self.goal_held_before_step = self.goal_held_steps
        held = self._failure() is None and self.goal_holds()
        self.goal_held_steps = self.goal_held_steps + 1 if held else 0

    def evaluate(self) -> dict[str, torch.Tensor]:
        # Why success needs the goal to hold for SUCCESS_HOLD_S, with the last step judged on the
        # pose alone: replay by env states (ManiSkill's `--use-env-states`) sets the recorded
        # state before each step and reads `success` from the step it then simulates. The env
        # state is poses and velocities only; PhysX's contact and solver caches and its sleep
        # counters are not in it, and setting a state wakes every body and restarts its sleep
        # count. Live, PhysX stops a body that has moved slowly (below its sleep threshold) for a
        # while: a ball rolling at 2.2 cm/s in the box, above STATIC_LINEAR_SPEED, stopped dead
        # in one step, while the same step from the recorded state kept it rolling. At an impact,
        # or while a finger brushes the object, a step from the recorded state also differs
        # from the live one well beyond the velocity and contact thresholds, but barely in pose.
        # So the dynamic part of the verdict (`_settled`) is only ever taken from live steps:
        # the steps before the last are the counter, which is in get_state_dict() and so set as
        # recorded by a replay; the last step, the one a replay simulates, adds its pose only.
        # (Judged on one step's full verdict, 3 of 10 recorded assisted pick_place episodes
        # replayed by state as failed; with the full verdict on the last of the held steps, a
        # CI run still saw 2 of 3 flip.)
        self.failure_reason = self._failure()
        self.is_success = (self.failure_reason is None
                           and self.goal_held_before_step >= self.success_hold_steps - 1
                           and self._goal_pose_reached())
        return {
            "success": torch.tensor([self.is_success]),
            "fail": torch.tensor([self.failure_reason is not None]),
        }

    def get_state_dict(self) -> dict[str, Any]:
        """ManiSkill's simulation state plus the task's own (`TASK_STATE_KEY`)."""
        state = super().get_state_dict()
        held = torch.full((self.num_envs, 1), float(self.goal_held_steps))
        before = torch.full((self.num_envs, 1), float(self.goal_held_before_step))
        state[TASK_STATE_KEY] = {"goal_held_steps": held, "goal_held_before_step": before}
        return state

    def set_state_dict(self, state: dict[str, Any], env_idx: torch.Tensor | None = None) -> None:
        """Inverse of `get_state_dict`; a state without the task's group (recorded before it
        existed) leaves the goal counter as it is."""
        state = dict(state)
        task = state.pop(TASK_STATE_KEY, None) or {}
        super().set_state_dict(state, env_idx)
        if (held := task.get("goal_held_steps")) is not None:
            self.goal_held_steps = _count(held)
            before = task.get("goal_held_before_step")
            # A state recorded before that key existed: a count above zero means the goal held
            # on the step itself too, so it began one lower (exact but for the count's reset).
            self.goal_held_before_step = (_count(before) if before is not None
                                          else max(self.goal_held_steps - 1, 0))

    def _get_obs_extra(self, info: dict) -> dict:
        return {}

    def compute_sparse_reward(self, obs: Any, action: torch.Tensor, info: dict) -> torch.Tensor:
        return info["success"].float()


def _count(value: Any) -> int:
    """A step count from a state: (num_envs, 1) from get_state_dict, (1,) from an unbatched
    trajectory file."""
    return int(np.asarray(value, dtype=np.float64).reshape(-1)[0])
