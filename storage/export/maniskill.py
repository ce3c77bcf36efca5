"""Export recordings as a ManiSkill trajectory dataset (``name.h5`` + ``name.json``).

The files follow what ManiSkill's ``RecordEpisode`` writes, so ManiSkill's own tools read them:
``python -m sim.replay --traj-path name.h5 [--use-env-states]`` is ManiSkill's replay tool with
Tandem's tasks registered (``python -m mani_skill.trajectory.replay_trajectory`` alone cannot
make a Tandem env). Per episode a group ``traj_<i>`` with ``actions`` (T, A) float32,
``terminated``/``truncated`` (T,) and, when the recording holds an env state for every step plus
the final one, ``env_states`` (T + 1 states, nested like ``env.get_state_dict()``, including the
task's own ``task/goal_held_steps``, without which a replay by env states could not reach the
recorded outcome). The JSON holds ``env_info`` (``env_id``, ``env_kwargs``,
``max_episode_steps``) and per episode its seed, reset kwargs, control mode and length, which
is what replaying the actions from ``env.reset(seed=..., options=...)`` needs.

ManiSkill's format has only a file-level ``source_type``; the per-step provenance is kept in
each group's ``tandem`` subgroup (``control_source``, ``arm_source``, ``hand_source``,
``intervention``, ``pre_intervention``, ``policy_proposal``, ``policy_uncertainty``...) so a
replayed dataset still says who drove each step and each body part, and which steps preceded a
take-over; each episode's JSON ``info`` has ``steps_by_part`` (steps per source for
the arm and for the hand).
"""

from __future__ import annotations

import json
import os
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from protocol.vocabulary import BodyPart, EpisodeOutcome
from storage.export.episode_arrays import EpisodeArrays, load_episode_arrays
from storage.export.errors import ExportError
from storage.recording.env_state import unflatten_env_state


@dataclass(frozen=True)
class ManiSkillExport:
    """What :func:`export_maniskill` wrote."""

    h5_path: Path
    json_path: Path
    episodes: int
    with_env_states: int  # episodes that carry T + 1 env states


def _env_kwargs(episode: EpisodeArrays) -> dict[str, Any]:
    return {**episode.meta.env_kwargs, "control_mode": episode.meta.control_mode}


def _unbatched(array: np.ndarray) -> np.ndarray:
    # A state taken straight from get_state_dict() keeps its batch of one env: (1, D) -> (D,),
    # the per-env layout of ManiSkill's own trajectory files.
    return array[0] if array.ndim >= 2 and array.shape[0] == 1 else array


def _env_states(episode: EpisodeArrays) -> list[dict[str, np.ndarray]] | None:
    if episode.final_env_state is None or any(s is None for s in episode.env_states):
        return None
    states = [{key: _unbatched(np.asarray(value)) for key, value in state.items()}
              for state in [*episode.env_states, episode.final_env_state]
              if state is not None]
    keys = set(states[0])
    if any(set(s) != keys for s in states):
        return None
    return states


def _write_nested(group: h5py.Group, nested: dict[str, Any]) -> None:
    for key, value in nested.items():
        if isinstance(value, dict):
            _write_nested(group.create_group(key, track_order=True), value)
        else:
            group.create_dataset(key, data=value)


def _check_replayable(episode: EpisodeArrays) -> None:
    if episode.meta.seed is None:
        raise ExportError(f"{episode.path}: no reset seed recorded; it cannot be replayed")
    expected = np.arange(episode.episode_step[0], episode.episode_step[0] + episode.length)
    if episode.episode_step[0] != 0 or not np.array_equal(episode.episode_step, expected):
        raise ExportError(
            f"{episode.path}: steps are missing (dropped or cut); replaying its actions from the "
            "seed would not reproduce it"
        )


def export_maniskill(
    recordings: Sequence[str | os.PathLike[str]],
    h5_path: str | os.PathLike[str],
    *,
    source_desc: str | None = None,
    episode_ids: Sequence[str] | None = None,
) -> ManiSkillExport:
    """Write ``recordings`` as one ManiSkill trajectory file ``h5_path`` (+ the ``.json``).

    All episodes must share ``env_id``, ``env_kwargs`` and ``control_mode`` (ManiSkill keeps
    one ``env_info`` per file), have a seed and no missing steps. ``episode_ids`` are the
    index's ids of the recordings, in order (``info.tandem_episode_id``, what
    ``GET /api/v1/episodes/{id}`` knows them by); the recording's own id stays beside it as
    ``info.tandem_recording_id``. Both files are written aside and moved into place at the end,
    so a failed export leaves nothing behind.
    """
    if not recordings:
        raise ExportError("nothing to export: no recordings given")
    if episode_ids is not None and len(episode_ids) != len(recordings):
        raise ExportError(f"{len(episode_ids)} episode ids for {len(recordings)} recordings")
    h5_path = Path(h5_path)
    if h5_path.suffix != ".h5":
        raise ExportError(f"the trajectory file must end in .h5, got {h5_path}")
    json_path = h5_path.with_suffix(".json")
    if h5_path.exists() or json_path.exists():
        raise ExportError(f"{h5_path} or its .json already exists")
    episodes = [load_episode_arrays(path) for path in recordings]
    first = episodes[0]
    env_info = {"env_id": first.meta.env_id, "env_kwargs": _env_kwargs(first),
                "max_episode_steps": first.meta.max_episode_steps}
    for episode in episodes:
        _check_replayable(episode)
        if (episode.meta.env_id, _env_kwargs(episode)) != (env_info["env_id"],
                                                           env_info["env_kwargs"]):
            raise ExportError(f"{episode.path}: env {episode.meta.env_id} {_env_kwargs(episode)} "
                              f"differs from the first episode's; export them separately")

    created = _missing_parents(h5_path.parent)
    h5_path.parent.mkdir(parents=True, exist_ok=True)
    staged_h5 = h5_path.with_name(f".{h5_path.name}.partial-{os.getpid()}")
    staged_json = json_path.with_name(f".{json_path.name}.partial-{os.getpid()}")
    try:
        with_states = _write(episodes, staged_h5, staged_json, env_info, source_desc,
                             episode_ids)
        if h5_path.exists() or json_path.exists():
            raise ExportError(f"{h5_path} or its .json appeared while exporting")
        os.replace(staged_json, json_path)
        os.replace(staged_h5, h5_path)
    except BaseException:
        for leftover in (staged_h5, staged_json):
            leftover.unlink(missing_ok=True)
        for directory in created:  # innermost first
            try:
                directory.rmdir()
            except OSError:
                break
        raise
    return ManiSkillExport(h5_path=h5_path, json_path=json_path, episodes=len(episodes),
                           with_env_states=with_states)


def _steps_by_part(episode: EpisodeArrays) -> dict[str, dict[str, int]]:
    """``{"arm": {source: steps}, "hand": {...}}``, as the index's ``steps_by_part``."""
    return {part.value: dict(Counter(sources)) for part, sources in
            ((BodyPart.ARM, episode.arm_source), (BodyPart.HAND, episode.hand_source))}


def _missing_parents(directory: Path) -> list[Path]:
    """The directories an export would create for ``directory``, innermost first."""
    missing = []
    while not directory.exists():
        missing.append(directory)
        directory = directory.parent
    return missing


def _write(episodes: list[EpisodeArrays], h5_path: Path, json_path: Path,
           env_info: dict[str, Any], source_desc: str | None,
           episode_ids: Sequence[str] | None) -> int:
    """Write the trajectory file and its JSON; the number of episodes with env states."""
    json_episodes = []
    with_states = 0
    with h5py.File(h5_path, "w") as h5:
        for index, episode in enumerate(episodes):
            group = h5.create_group(f"traj_{index}", track_order=True)
            length = episode.length
            ended = episode.outcome in (EpisodeOutcome.SUCCEEDED, EpisodeOutcome.FAILED)
            terminated = np.zeros(length, dtype=bool)
            truncated = np.zeros(length, dtype=bool)
            terminated[-1] = ended
            truncated[-1] = not ended
            group.create_dataset("actions", data=episode.action.astype(np.float32))
            group.create_dataset("terminated", data=terminated)
            group.create_dataset("truncated", data=truncated)
            states = _env_states(episode)
            if states is not None:
                stacked = {key: np.stack([s[key] for s in states]) for key in states[0]}
                _write_nested(group.create_group("env_states", track_order=True),
                              unflatten_env_state(stacked))
                with_states += 1
            provenance = group.create_group("tandem", track_order=True)
            provenance.create_dataset("control_source",
                                      data=np.array(episode.control_source, dtype="S"))
            provenance.create_dataset("arm_source", data=np.array(episode.arm_source, dtype="S"))
            provenance.create_dataset("hand_source",
                                      data=np.array(episode.hand_source, dtype="S"))
            provenance.create_dataset("trigger", data=np.array(episode.trigger, dtype="S"))
            provenance.create_dataset("intervention", data=episode.intervention)
            provenance.create_dataset("pre_intervention", data=episode.pre_intervention)
            provenance.create_dataset("policy_uncertainty", data=episode.policy_uncertainty)
            provenance.create_dataset("policy_proposal", data=episode.policy_proposal)
            provenance.create_dataset("switch_prob", data=episode.switch_prob)
            provenance.create_dataset("sim_time", data=episode.sim_time)
            provenance.create_dataset("wall_time_ns", data=episode.wall_time_ns)
            seed = int(episode.meta.seed)  # type: ignore[arg-type]
            reset_kwargs: dict[str, Any] = {"seed": seed}
            if episode.meta.reset_options:
                reset_kwargs["options"] = episode.meta.reset_options
            json_episodes.append({
                "episode_id": index,
                "episode_seed": seed,
                "reset_kwargs": reset_kwargs,
                "control_mode": episode.meta.control_mode,
                "elapsed_steps": length,
                "success": episode.outcome == EpisodeOutcome.SUCCEEDED,
                "info": {"tandem_episode_id": (episode_ids[index] if episode_ids is not None
                                               else episode.meta.episode_id),
                         "tandem_recording_id": episode.meta.episode_id,
                         "tandem_session_id": episode.meta.session_id,
                         "outcome": episode.outcome,
                         "intervention_steps": int(episode.intervention.sum()),
                         "steps_by_part": _steps_by_part(episode)},
            })
    json_path.write_text(json.dumps({
        "env_info": env_info,
        "episodes": json_episodes,
        "source_type": "teleoperation",
        "source_desc": source_desc or (
            "Tandem human-in-the-loop collection: human teleoperation, autonomous policies and "
            "human corrections; per-step control source in traj_<i>/tandem/control_source"),
    }, indent=2))
    return with_states
