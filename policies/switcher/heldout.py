"""A switcher's held-out set in the compact form that ships beside the checkpoints.

`tandem eval switcher` needs, per held-out episode, what the four Table III variants consume at
every frame (the object cloud in the robot base frame, the joint positions, the end-effector
pose), the episode's camera pose (the camera-frame ablation), its frame time and its switch
frame (the soft labels follow from it, `SwitcherEpisode.labels`). That is all this file holds.
The recordings it comes from (MCAP: every step's state, actions, cloud and provenance) take
~1.8 MB an episode and do not ship; the shipped 80 episodes take 4.1 MB here.

Clouds keep their first `N_POINTS` points: the stored clouds are random resamples, so that is a
random subset, the one training cuts (`dataset.stack_frames`) and as many as the network's
``n_points`` and the live detector feed it. They are float16: the object's points lie within
0.55 m of the robot base, where float16 rounds by at most 0.25 mm, against 1-2 mm of simulated
depth noise and the 2 mm jitter the switcher is trained with. The clouds are ~90 % of the bytes;
joints and poses stay float32. ``stands_for`` names, episode by episode, the checkpoint's
held-out episode that each stored one is (the same id) or records again (same seed and
operator: `tandem collect switcher-heldout`); `HeldOutFeatures.belongs_to` tells whether a file
is a checkpoint's held-out set.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from policies.checkpoints import CHECKPOINT_DIR
from policies.errors import DatasetError
from policies.switcher.dataset import SwitcherEpisode

FORMAT = "tandem-switcher-heldout"
FORMAT_VERSION = 1
N_POINTS = 128
HELDOUT_FEATURES_PATH: Path = CHECKPOINT_DIR / "switcher_heldout.npz"
"""The shipped switcher's held-out features (`tandem eval switcher` reads it by default)."""

_READ_ERRORS = (OSError, KeyError, ValueError, TypeError, IndexError, EOFError,
                zipfile.BadZipFile, zlib.error)


@dataclass(frozen=True)
class HeldOutFeatures:
    """Held-out episodes (clouds cut to `N_POINTS`) and what they stand for."""

    episodes: list[SwitcherEpisode]
    stands_for: tuple[str, ...]
    """Per episode, the checkpoint held-out episode id it is (or records again)."""
    provenance: dict[str, Any] = field(default_factory=dict)

    def belongs_to(self, metadata: Mapping[str, Any]) -> bool:
        """Whether these are the held-out episodes of a checkpoint with `metadata`."""
        wanted = list(metadata.get("held_out_episode_ids") or [])
        return bool(wanted) and sorted(wanted) == sorted(self.stands_for)


def save_heldout_features(
    path: str | os.PathLike[str], episodes: Sequence[SwitcherEpisode],
    stands_for: Sequence[str], provenance: Mapping[str, Any] | None = None,
    n_points: int = N_POINTS,
) -> Path:
    """Write `episodes` (clouds cut to their first `n_points`) to `path` atomically."""
    if not episodes:
        raise DatasetError("no held-out switcher episodes to save")
    if len(stands_for) != len(episodes):
        raise DatasetError(f"{len(stands_for)} held-out ids for {len(episodes)} episodes")
    short = [e.episode_id for e in episodes if e.points.shape[1] < n_points]
    if short:
        raise DatasetError(f"{short[0]} has clouds of fewer than {n_points} points")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    np.savez_compressed(
        tmp,
        format=np.array(FORMAT), format_version=np.array(FORMAT_VERSION),
        points=np.concatenate([e.points[:, :n_points] for e in episodes]).astype(np.float16),
        joint_q=np.concatenate([e.joint_q for e in episodes]).astype(np.float32),
        ee_pose=np.concatenate([e.ee_pose for e in episodes]).astype(np.float32),
        lengths=np.array([e.n_frames for e in episodes], dtype=np.int32),
        switch_frames=np.array([e.switch_frame for e in episodes], dtype=np.int32),
        control_dt=np.array([e.control_dt for e in episodes]),
        camera_poses=np.stack([e.camera_pose for e in episodes]),
        episode_ids=np.array([e.episode_id for e in episodes]),
        object_ids=np.array([e.object_id for e in episodes]),
        sources=np.array([e.source for e in episodes]),
        stands_for=np.array(list(stands_for)),
        provenance=np.array(json.dumps(dict(provenance or {}), sort_keys=True)),
    )
    os.replace(tmp, path)
    return path


def load_heldout_features(path: str | os.PathLike[str] = HELDOUT_FEATURES_PATH) -> HeldOutFeatures:
    """The held-out set at `path`; `DatasetError` (one line) if missing, corrupt or malformed."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"no switcher held-out features at {path}")
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {key: npz[key] for key in npz.files}  # each npz[key] decompresses anew
        if str(data["format"]) != FORMAT or int(data["format_version"]) != FORMAT_VERSION:
            raise ValueError(f"format {data['format']!s} {data['format_version']!s}, "
                             f"not {FORMAT} {FORMAT_VERSION}")
        lengths = data["lengths"].astype(np.int64)
        ends = np.cumsum(lengths)
        if ends[-1] != data["points"].shape[0] or np.any(lengths <= 0):
            raise ValueError(f"episode lengths add up to {ends[-1]} frames, the arrays have "
                             f"{data['points'].shape[0]}")
        for key in ("points", "joint_q", "ee_pose", "camera_poses", "control_dt"):
            if not np.all(np.isfinite(data[key])):
                raise ValueError(f"{key} has non-finite entries")
        episodes = [
            SwitcherEpisode(
                episode_id=str(data["episode_ids"][i]),
                points=data["points"][a:b].astype(np.float32),
                joint_q=data["joint_q"][a:b].astype(np.float64),
                ee_pose=data["ee_pose"][a:b].astype(np.float64),
                switch_frame=int(data["switch_frames"][i]),
                control_dt=float(data["control_dt"][i]),
                object_id=str(data["object_ids"][i]),
                source=str(data["sources"][i]),
                camera_pose=data["camera_poses"][i].astype(np.float64),
            )
            for i, (a, b) in enumerate(zip(ends - lengths, ends, strict=True))
        ]
        stands_for = tuple(str(s) for s in data["stands_for"])
        if len(stands_for) != len(episodes):
            raise ValueError(f"{len(stands_for)} held-out ids for {len(episodes)} episodes")
        provenance = json.loads(str(data["provenance"]))
    except DatasetError as exc:
        raise DatasetError(
            f"{path} is not a readable switcher held-out feature file: {exc}") from exc
    except _READ_ERRORS as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DatasetError(f"{path} is not a readable switcher held-out feature file "
                           f"(corrupt or truncated?): {reason}") from exc
    return HeldOutFeatures(episodes, stands_for, provenance)
