"""Task-policy training data: demonstrations, step by step, and the samples cut from them.

A demonstration (`Demonstration`) is what a reader produced: per step the `TaskFrame` the action
was chosen on and the action applied (absolute joint targets, arm then hand: the label). It
comes from storage (`policies.task.recorded`: successful episodes recorded through the server)
or from the scripted controller (`policies.task.sim_demos`, development only).

`episode_arrays` turns one into network inputs and targets under an `InputSpec`:

- **inputs**: the frame vector, and for points input the cloud resampled to the spec's size
  (seeded per episode, so a dataset rebuilds identically). While the camera cannot see the
  object (inside a closed hand) its last cloud is carried forward, as the session's scene hands
  its policies the last cloud it saw; steps before the first cloud are left out;
- **action chunk** (`chunk` steps): the actions of steps t .. t+chunk-1 (the last repeated past
  the end); the arm as the end-effector motion from the pose of the arm targets in force at t to
  the pose of each step's targets (`policies.task.arm_space`: from the command, not from the
  measured joints, which lag it by a hidden amount), the hand as absolute targets (its commands
  are postures);
- **closure**: whether step t's hand command is closed (`policies.task.closure`);
- **auxiliary pose targets** (the seed's auxiliary head): the target's position and each
  fixture's position in the end-effector frame at t, and the end effector's position at the
  demonstration's last step (the seed's final gripper pose). For points input the object's true
  position is a label the network must recover from the cloud.

Demonstrations are split into train and held-out parts by a hash of their id.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from policies.errors import DatasetError
from policies.geometry import pose7_to_matrix
from policies.task.arm_space import ArmSpace, motion_between
from policies.task.closure import is_closed
from policies.task.features import InputSpec, TaskFrame, cloud_of, frame_vector

HELD_OUT_FRACTION = 0.2


@dataclass(frozen=True)
class Demonstration:
    """One demonstrated episode: frames and the actions applied on them."""

    episode_id: str
    source: str  # "storage:<mode>" or "scripted"
    object_id: str
    frames: list[TaskFrame]
    actions: np.ndarray  # (T, action_dim)
    # Per step, for a dataset version (`policies.task.versioned`; None: every step a
    # demonstration): the `policies.task.weighting.StepClass`, and the policy's proposal (the
    # DAgger label, NaN where none was recorded or the step was not the human's).
    classes: np.ndarray | None = None  # (T,) int8
    proposals: np.ndarray | None = None  # (T, action_dim)
    split_group: str | None = None  # demonstrations cut from one episode split together

    def __post_init__(self) -> None:
        if len(self.frames) != len(self.actions) or len(self.frames) < 1:
            raise DatasetError(f"{self.episode_id}: {len(self.frames)} frames for "
                               f"{len(self.actions)} actions")
        if not np.all(np.isfinite(self.actions)):
            raise DatasetError(f"{self.episode_id}: non-finite actions")
        for name in ("classes", "proposals"):
            value = getattr(self, name)
            if value is not None and len(value) != len(self.actions):
                raise DatasetError(f"{self.episode_id}: {len(value)} {name} for "
                                   f"{len(self.actions)} steps")

    @property
    def n_steps(self) -> int:
        """Number of steps."""
        return len(self.frames)


@dataclass(frozen=True)
class EpisodeArrays:
    """One demonstration as network inputs and targets (indexed by kept step)."""

    episode_id: str
    vectors: np.ndarray  # (T, D) float32
    clouds: np.ndarray | None  # (T, N, 3) float32, base frame (not centred)
    chunks: np.ndarray  # (T, H, 6 + n_hand): end-effector motions, hand targets
    closed: np.ndarray  # (T,) float32 0/1
    aux: np.ndarray  # (T, X) float32
    classes: np.ndarray | None = None  # (T,) int8 StepClass; None: all demonstrations
    proposals: np.ndarray | None = None  # (T, 6 + n_hand) next-step proposal, NaN where none

    @property
    def n_steps(self) -> int:
        """Number of steps."""
        return int(len(self.vectors))


def aux_dim(spec: InputSpec) -> int:
    """Length of the auxiliary pose target: target, fixtures, final end effector."""
    return 3 + 3 * len(spec.fixtures) + 3


def _in_ee_frame(ee_pose: np.ndarray, position: np.ndarray) -> np.ndarray:
    matrix = pose7_to_matrix(ee_pose)
    return matrix[:3, :3].T @ (np.asarray(position, dtype=np.float64)[:3] - matrix[:3, 3])


def _aux_target(frame: TaskFrame, spec: InputSpec, final_ee: np.ndarray) -> np.ndarray:
    parts = [_in_ee_frame(frame.ee_pose, frame.objects[frame.target])]
    parts += [_in_ee_frame(frame.ee_pose, frame.objects[name]) for name in spec.fixtures]
    parts.append(np.asarray(final_ee, dtype=np.float64)[:3])
    return np.concatenate(parts)


def chunk_index(n: int, chunk: int) -> np.ndarray:
    """(n, chunk) step indices t .. t+chunk-1, the last step repeated past the end."""
    return np.minimum(np.arange(n)[:, None] + np.arange(chunk)[None, :], n - 1)


def action_chunks(actions: np.ndarray, arm_base: np.ndarray, arm: ArmSpace, chunk: int
                  ) -> np.ndarray:
    """(T, chunk, 6 + n_hand) targets: the end-effector motion from the pose of `arm_base` (the
    arm targets in force at each step) to the pose of each of the next `chunk` actions' arm
    targets, and those actions' hand targets."""
    actions = np.asarray(actions, dtype=np.float64)
    n_arm = len(arm.spec.arm_joint_names)
    index = chunk_index(len(actions), chunk)
    targets = arm.poses(actions[:, :n_arm])[index]  # (T, chunk, 4, 4)
    base = np.broadcast_to(arm.poses(arm_base)[:, None], targets.shape)
    return np.concatenate([motion_between(base, targets), actions[index][:, :, n_arm:]], axis=-1)


def episode_arrays(demo: Demonstration, spec: InputSpec, arm: ArmSpace, chunk: int,
                   seed: int = 0) -> EpisodeArrays | None:
    """The demonstration's inputs and targets, or None when no step is usable (a points policy
    on a demonstration whose object was never seen)."""
    rng = np.random.default_rng([seed, int(_split_key(demo.episode_id) * 2**32)])
    keep: list[int] = []
    vectors: list[np.ndarray] = []
    clouds: list[np.ndarray] = []
    last: np.ndarray | None = None
    for t, frame in enumerate(demo.frames):
        cloud = None
        if spec.uses_points:
            if frame.points is not None:
                last = cloud_of(frame, spec, rng)
            if last is None:
                continue
            cloud = last
            clouds.append(cloud)
        vectors.append(frame_vector(frame, spec, cloud))
        keep.append(t)
    if not keep:
        return None
    frames = [demo.frames[t] for t in keep]
    actions = demo.actions[keep]
    arm_base = np.stack([f.command_or_measured()[:spec.n_arm] for f in frames])
    final_ee = demo.frames[-1].ee_pose
    proposals = None
    if demo.proposals is not None:
        # In the chunk's space (its first step), so a loss can compare it with the prediction.
        raw = np.asarray(demo.proposals, dtype=np.float64)[keep]
        known = np.all(np.isfinite(raw), axis=1)
        filled = np.where(known[:, None], raw, actions)
        proposals = action_chunks(filled, arm_base, arm, 1)[:, 0].astype(np.float32)
        proposals[~known] = np.nan
    return EpisodeArrays(
        episode_id=demo.episode_id,
        vectors=np.stack(vectors).astype(np.float32),
        clouds=np.stack(clouds).astype(np.float32) if spec.uses_points else None,
        chunks=action_chunks(actions, arm_base, arm, chunk).astype(np.float32),
        closed=is_closed(arm.spec, actions[:, spec.n_arm:]).astype(np.float32),
        aux=np.stack([_aux_target(f, spec, final_ee) for f in frames]).astype(np.float32),
        classes=None if demo.classes is None else np.asarray(demo.classes, np.int8)[keep],
        proposals=proposals,
    )


@dataclass(frozen=True)
class Samples:
    """Every step of several episodes stacked: what a training batch indexes into."""

    vectors: np.ndarray  # (S, D)
    clouds: np.ndarray | None  # (S, N, 3)
    chunks: np.ndarray  # (S, H, 6 + n_hand)
    closed: np.ndarray  # (S,)
    aux: np.ndarray  # (S, X)
    episode: np.ndarray  # (S,) index of the sample's episode (for bootstrap weights)
    classes: np.ndarray | None = None  # (S,) int8 StepClass (None: all demonstrations)
    proposals: np.ndarray | None = None  # (S, 6 + n_hand), NaN rows where none

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(len(self.vectors))


def stack_samples(episodes: Sequence[EpisodeArrays]) -> Samples:
    """The steps of `episodes` as one sample set."""
    if not episodes:
        raise DatasetError("no task-policy episodes to stack")
    clouds = None
    if episodes[0].clouds is not None:
        clouds = np.concatenate([e.clouds for e in episodes if e.clouds is not None])
    return Samples(
        vectors=np.concatenate([e.vectors for e in episodes]),
        clouds=clouds,
        chunks=np.concatenate([e.chunks for e in episodes]),
        closed=np.concatenate([e.closed for e in episodes]),
        aux=np.concatenate([e.aux for e in episodes]),
        episode=np.concatenate([np.full(e.n_steps, i) for i, e in enumerate(episodes)]),
        classes=_stacked_classes(episodes),
        proposals=_stacked_proposals(episodes),
    )


def _stacked_classes(episodes: Sequence[EpisodeArrays]) -> np.ndarray | None:
    if all(e.classes is None for e in episodes):
        return None
    return np.concatenate([np.zeros(e.n_steps, np.int8) if e.classes is None else e.classes
                           for e in episodes])


def _stacked_proposals(episodes: Sequence[EpisodeArrays]) -> np.ndarray | None:
    if all(e.proposals is None for e in episodes):
        return None
    width = episodes[0].chunks.shape[-1]
    return np.concatenate([np.full((e.n_steps, width), np.nan, np.float32)
                           if e.proposals is None else e.proposals for e in episodes])


def split_demonstrations(demos: Sequence[Demonstration],
                         held_out_fraction: float = HELD_OUT_FRACTION
                         ) -> tuple[list[Demonstration], list[Demonstration]]:
    """(train, held_out) by a hash of the episode id: deterministic, independent of order; one
    demonstration alone is all train (a smoke run has nothing to hold out)."""
    if not 0.0 <= held_out_fraction < 1.0:
        raise DatasetError(f"held-out fraction must be in [0, 1), got {held_out_fraction}")
    # By group: the demonstrations cut from one episode (a dataset version's corrective
    # segments) go to one side together, so no held-out step has a neighbour in training.
    groups = sorted({d.split_group or d.episode_id for d in demos}, key=_split_key)
    n_held = min(round(held_out_fraction * len(groups)), len(groups) - 1)
    if held_out_fraction > 0 and len(groups) >= 2:
        n_held = max(n_held, 1)
    held = set(groups[:n_held])
    ordered = sorted(demos, key=lambda d: (_split_key(d.split_group or d.episode_id),
                                           d.episode_id))
    return ([d for d in ordered if (d.split_group or d.episode_id) not in held],
            [d for d in ordered if (d.split_group or d.episode_id) in held])


def _split_key(episode_id: str) -> float:
    return int.from_bytes(hashlib.sha256(episode_id.encode()).digest()[:8], "big") / 2.0**64
