"""`Workcell`: one simulated task with one robot — the façade the session worker drives.

It hides ManiSkill/torch behind numpy: `step()` takes an absolute joint-target action in
`RobotSpec` order, clips it to the joint limits, advances one control step (1 / control_hz s),
and returns an `Observation` whose poses are all in the ROBOT BASE frame. A non-finite physics
state raises `NonFiniteStateError` instead of silently streaming NaNs to operators and
recordings; the workcell then refuses to step until `reset()` or `restore_state()`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Self, cast

import numpy as np

import sim.assets  # noqa: F401  (MS_ASSET_DIR before mani_skill)
from sim.errors import (
    InvalidActionError,
    InvalidStateError,
    NonFiniteStateError,
    SimError,
    WorkcellClosedError,
)
from sim.layout import camera_in_base
from sim.pointcloud import (
    DEFAULT_CAMERA,
    CameraSpec,
    geometric_point_cloud,
    rendered_point_cloud,
)
from sim.registry import env_id, register_all
from sim.robots.specs import RobotSpec, get_robot_spec

if TYPE_CHECKING:
    from sim.tasks.base import TandemTaskEnv

POINT_SOURCES = ("geometry", "camera")
_STATE_FORMAT = 1


@dataclass
class Observation:
    """Everything the server, recorder and policies read after a step (robot base frame)."""

    step: int  # control steps since reset
    sim_time: float  # s since reset
    joint_names: list[str]  # all active robot joints, articulation order
    qpos: np.ndarray
    qvel: np.ndarray
    arm_q: np.ndarray  # action-ordered arm joint positions
    hand_q: np.ndarray  # action-ordered hand/gripper joint positions
    ee_pose: np.ndarray  # (7,) xyz + quaternion wxyz of the ee link
    objects: dict[str, np.ndarray]  # name -> (7,) pose; the target and the task's fixtures
    target_object: str  # key of the target in `objects`
    goal_pose: np.ndarray | None  # (7,) where the target should end up, if one place
    success: bool
    failure: str | None  # e.g. "object_fell_off_table"; None while the episode can go on


def _pose7(pose: Any) -> np.ndarray:
    return np.concatenate(
        [np.asarray(pose.p, dtype=np.float64), np.asarray(pose.q, dtype=np.float64)])


def _to_numpy(tree: Any) -> Any:
    if isinstance(tree, dict):
        return {k: _to_numpy(v) for k, v in tree.items()}
    return tree.detach().cpu().numpy().copy()


def _to_torch(tree: Any) -> Any:
    import torch

    if isinstance(tree, dict):
        return {k: _to_torch(v) for k, v in tree.items()}
    return torch.as_tensor(np.asarray(tree))


class Workcell:
    """One ManiSkill task env (CPU physics, single env) for one Tandem robot."""

    def __init__(
        self,
        task: str,
        robot: str = "xarm7_ability",
        *,
        camera: bool = False,
        camera_spec: CameraSpec = DEFAULT_CAMERA,
        object_split: str = "train",
    ) -> None:
        import gymnasium as gym

        self.task: str = task
        self.robot: str = robot
        self.spec: RobotSpec = get_robot_spec(robot)
        self.control_hz: float = self.spec.control_hz
        self.camera = camera
        register_all()
        self._gym_env = gym.make(
            env_id(task),
            robot_uids=self.spec.agent_uid,
            obs_mode="none",
            reward_mode="none",
            control_mode="pd_joint_pos",
            sim_backend="physx_cpu",
            # No renderer at all unless a camera is wanted: faster start, no Vulkan needed.
            render_backend="cpu" if camera else "none",
            depth_camera=camera,
            camera=camera_spec,
            object_split=object_split,
        )
        # A Tandem env id: what gym wraps is one of Tandem's tasks.
        self._env = cast("TandemTaskEnv", self._gym_env.unwrapped)
        self._lower = self.spec.action_lower
        self._upper = self.spec.action_upper
        self._step = 0
        self._closed = False
        self._broken: str | None = None
        self._index_joints()

    # ------------------------------------------------------------------ episode
    def reset(self, seed: int, options: dict | None = None) -> Observation:
        """Start an episode from the seeded initial state (`options`: object_split, object_id)."""
        self._check_open()
        self._env.reset(seed=int(seed), options=dict(options or {}))
        self._index_joints()  # a reconfigure rebuilds the articulation
        self._step = 0
        self._broken = None
        return self.observe()

    def step(self, action: np.ndarray) -> Observation:
        """Apply absolute joint targets (arm then hand/gripper) for one control step."""
        self._check_open()
        if self._broken is not None:
            raise NonFiniteStateError(f"state is not finite ({self._broken}); reset or restore")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.spec.action_dim,):
            raise InvalidActionError(
                f"{self.robot} action must have shape ({self.spec.action_dim},), got {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise InvalidActionError("action contains NaN or infinity")
        import torch

        a = np.clip(a, self._lower, self._upper)
        self._env.step(torch.as_tensor(a, dtype=torch.float32)[None])
        self._step += 1
        self._check_finite()
        return self.observe()

    def observe(self) -> Observation:
        """The current observation, without stepping."""
        self._check_open()
        env = self._env
        robot = env.agent.robot
        qpos = robot.get_qpos()[0].cpu().numpy().astype(np.float64)
        qvel = robot.get_qvel()[0].cpu().numpy().astype(np.float64)
        base_inv = env.base_pose_world.inv()
        ee = base_inv * env.actor_pose_world(robot.links_map[self.spec.ee_link])
        objects = {
            name: _pose7(base_inv * env.actor_pose_world(a))
            for name, a in env.task_actors().items()
        }
        goal = env.goal_pose_world()
        return Observation(
            step=self._step,
            sim_time=self._step / self.control_hz,
            joint_names=list(self._joint_names),
            qpos=qpos,
            qvel=qvel,
            arm_q=qpos[self._arm_idx],
            hand_q=qpos[self._hand_idx],
            ee_pose=_pose7(ee),
            objects=objects,
            target_object=env.target_spec.object_id,
            goal_pose=None if goal is None else _pose7(base_inv * goal),
            success=bool(env.is_success),
            failure=env.failure_reason,
        )

    # ------------------------------------------------------------------ point clouds
    def camera_in_base(self) -> dict[str, list[float]]:
        """This episode's depth camera in the robot base frame: ``eye`` and the ``target`` it
        looks at (it moves between episodes only when a reset asks for ``camera_jitter``)."""
        self._check_open()
        env = self._env
        return camera_in_base(env.camera_spec, env.base_pose_world.inv().to_transformation_matrix())

    def object_points(
        self, n: int = 512, *, source: str = "geometry", rng: np.random.Generator | None = None
    ) -> np.ndarray:
        """(n, 3) float32 target-object points in the robot base frame.

        `source="geometry"`: the object's mesh, camera-visibility mask and depth noise;
        `source="camera"`: the rendered depth camera's segmented pixels (`camera=True` only).
        """
        self._check_open()
        rng = rng if rng is not None else np.random.default_rng()
        env = self._env
        T_base_world = env.base_pose_world.inv().to_transformation_matrix()
        if source == "geometry":
            from sim.objects.meshes import object_mesh

            T_world_obj = env.actor_pose_world(env.target).to_transformation_matrix()
            return geometric_point_cloud(
                object_mesh(env.target_spec), T_world_obj, T_base_world, n, rng,
                camera=env.camera_spec,
            )
        if source == "camera":
            if not self.camera:
                raise SimError("source='camera' needs Workcell(..., camera=True)")
            from sim.tasks.base import DEPTH_CAMERA_NAME

            env.scene.update_render()
            cam = env.scene.sensors[DEPTH_CAMERA_NAME]
            cam.capture()
            images = cam.get_obs(rgb=False, depth=False, position=True, segmentation=True)
            # ManiSkill's minimal shader gives positions in integer millimetres.
            position = images["position"][0].cpu().numpy().astype(np.float64) / 1000.0
            segmentation = images["segmentation"][0, ..., 0].cpu().numpy()
            T_world_cam = cam.get_params()["cam2world_gl"][0].cpu().numpy()
            return rendered_point_cloud(
                position, segmentation, int(env.target._objs[0].per_scene_id),
                T_world_cam, T_base_world, n, rng,
            )
        raise SimError(f"unknown point source {source!r}; use one of {POINT_SOURCES}")

    # ------------------------------------------------------------------ rewind
    def sim_state(self) -> dict[str, Any]:
        """The simulation state as numpy arrays, read only: what a recording stores each step.

        Unlike `save_state` it leaves the live simulation untouched, so recording every step
        neither pays for a state write-back nor resets PhysX's solver caches each step.
        """
        self._check_open()
        return _to_numpy(self._env.get_state_dict())

    def save_state(self) -> dict[str, Any]:
        """A snapshot (numpy only, deep-copied) that `restore_state` returns to exactly.

        Saving also writes the snapshot back into the live simulation. PhysX keeps solver and
        contact caches that a restore cannot reproduce, so without this the steps after a
        restore differ from the steps after the save in the last float32 digit; with it both
        continue from the same freshly-set state and are bit-identical. (The live trajectory
        changes only at that float32 level compared with never saving.)
        """
        sim_state = self.sim_state()
        self._env.set_state_dict(_to_torch(copy.deepcopy(sim_state)))
        env = self._env
        return {
            "format": _STATE_FORMAT,
            "task": self.task,
            "robot": self.robot,
            "object_id": env.target_spec.object_id,
            "episode_seed": env.episode_seed,
            "step": self._step,
            "sim": sim_state,
        }

    def restore_state(self, state: dict[str, Any]) -> None:
        """Return to a snapshot taken by `save_state` of a workcell of the same task and robot."""
        self._check_open()
        if state.get("format") != _STATE_FORMAT:
            raise InvalidStateError(f"unknown state format {state.get('format')!r}")
        if state.get("task") != self.task or state.get("robot") != self.robot:
            raise InvalidStateError(
                f"state of {state.get('task')}/{state.get('robot')} "
                f"cannot be restored into {self.task}/{self.robot}"
            )
        env = self._env
        if state["object_id"] != env.target_spec.object_id:
            # Rebuild the scene with the snapshot's object first.
            self._env.reset(seed=int(state["episode_seed"]),
                            options={"object_id": state["object_id"]})
            self._index_joints()
        env.episode_seed = int(state["episode_seed"])
        try:
            env.set_state_dict(_to_torch(copy.deepcopy(state["sim"])))
        except KeyError as err:
            raise InvalidStateError(f"state does not match this scene: missing {err}") from err
        self._step = int(state["step"])
        self._broken = None
        env.evaluate()

    def restore_sim_state(self, sim_state: dict[str, Any], step: int) -> Observation:
        """Return to a `sim_state()` read earlier in this same episode (same scene and object:
        a session's rewind), at the workcell step `step` it was read at; the observation."""
        self._check_open()
        try:
            self._env.set_state_dict(_to_torch(copy.deepcopy(sim_state)))
        except KeyError as err:
            raise InvalidStateError(f"state does not match this scene: missing {err}") from err
        self._step = int(step)
        self._broken = None
        self._env.evaluate()
        return self.observe()

    # ------------------------------------------------------------------ misc
    @property
    def base_pose_world(self) -> np.ndarray:
        """(7,) pose of the robot base in the world (table) frame: xyz + wxyz."""
        self._check_open()
        return _pose7(self._env.base_pose_world)

    @property
    def env(self) -> TandemTaskEnv:
        """The underlying ManiSkill env (privileged access for scripted controllers and tests)."""
        self._check_open()
        return self._env

    def close(self) -> None:
        """Release the simulator; the workcell cannot be used afterwards."""
        if not self._closed:
            self._closed = True
            self._gym_env.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise WorkcellClosedError("workcell is closed")

    def _index_joints(self) -> None:
        names = [j.name for j in self._env.agent.robot.get_active_joints()]
        self._joint_names = names
        try:
            self._arm_idx = np.array([names.index(n) for n in self.spec.arm_joint_names])
            self._hand_idx = np.array([names.index(n) for n in self.spec.hand_joint_names])
        except ValueError as err:
            raise SimError(f"robot articulation lacks a joint of its spec: {err}") from err

    def _check_finite(self) -> None:
        import torch

        env = self._env
        robot = env.agent.robot
        bad = None
        if not (torch.isfinite(robot.get_qpos()).all() and torch.isfinite(robot.get_qvel()).all()):
            bad = "robot joint state"
        else:
            for name, actor in env.task_actors().items():
                if not torch.isfinite(actor.pose.raw_pose).all():
                    bad = f"pose of {name}"
                    break
        if bad is not None:
            self._broken = bad
            raise NonFiniteStateError(f"simulation became non-finite: {bad}")
