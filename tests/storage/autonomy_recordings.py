"""Autonomy-like episodes in a throwaway storage, for the dataset-version and retrain tests.

Each episode is written through the real recorder (synthetic values of the xArm7 + Ability
work cell's sizes, `storage.recording.synthetic`) with the control runs an autonomy episode has:
a hold, the task policy, a take-over (its ``takeover`` event with the pre-intervention window,
as the autonomy mode records it), the human's correction (the policy's proposal on every step:
the DAgger label), the policy again. The index is then rebuilt from the file
(`storage.reconcile`), as the server does when a recording closes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from protocol.vocabulary import ControlSource, TakeoverMethod, Trigger, TriggerKind
from sim.robots.specs import get_robot_spec
from storage.recording.synthetic import SyntheticControl, synthetic_meta, synthetic_step

SPEC = get_robot_spec("xarm7_ability")
_HOLD = SyntheticControl(ControlSource.HOLD, str(Trigger.failure("no_input")),
                         ControlSource.HOLD, ControlSource.HOLD)
_POLICY = SyntheticControl(ControlSource.POLICY_TASK, TriggerKind.MANUAL,
                           ControlSource.POLICY_TASK, ControlSource.POLICY_TASK)
_HUMAN = SyntheticControl(ControlSource.HUMAN, TriggerKind.MANUAL, ControlSource.HUMAN,
                          ControlSource.HUMAN)
_GRASP = SyntheticControl(ControlSource.POLICY_GRASP, TriggerKind.MANUAL,
                          ControlSource.POLICY_GRASP, ControlSource.POLICY_GRASP)
# The task policy's own grasp hand-over: the grasp policy grasps for it, then its grip holds
# while the task policy's arm carries (the task policy's authority throughout).
_HANDED_OVER = SyntheticControl(ControlSource.POLICY_TASK, TriggerKind.SWITCHER,
                                ControlSource.POLICY_GRASP, ControlSource.POLICY_GRASP)
_CARRY = SyntheticControl(ControlSource.POLICY_TASK, TriggerKind.MANUAL,
                          ControlSource.POLICY_TASK, ControlSource.POLICY_GRASP)
_CORRECTION = SyntheticControl(ControlSource.HUMAN_CORRECTION,
                               str(Trigger.takeover(TakeoverMethod.BUTTON)),
                               ControlSource.HUMAN_CORRECTION, ControlSource.HUMAN_CORRECTION)


@dataclass(frozen=True)
class Plan:
    """One episode: its outcome, runs of (steps, who) and mode; take-overs follow the runs
    (a correction run right after a policy run is a take-over with a `window`-step window)."""

    status: str = "succeeded"
    runs: tuple[tuple[int, str], ...] = ((2, "hold"), (20, "policy"), (12, "correction"),
                                         (10, "policy"))
    mode: str = "autonomy"
    window: int = 5
    operator: str | None = None


@dataclass
class Storage:
    """An index (SQLite under `root` unless `url` names another) and an object store (a local
    directory under `root` unless `store_url` names another, e.g. S3)."""

    root: Path
    url: str = ""
    store_url: str = ""
    episode_ids: list[str] = field(default_factory=list)
    seed: int = 0

    def __post_init__(self) -> None:
        from storage.db import sqlite_url_for, upgrade_database

        self.url = self.url or sqlite_url_for(self.root)
        upgrade_database(self.url)
        self.store_url = self.store_url or str(self.root / "store")

    @property
    def store_dir(self) -> Path:
        """The local store's directory (a local store only)."""
        return Path(self.store_url)

    def args(self) -> list[str]:
        """The command-line flags that name this storage."""
        return ["--database-url", self.url, "--object-store-url", self.store_url]

    def record(self, *plans: Plan) -> list[str]:
        """Record and index one episode per plan (each in a session of its own); their ids."""
        from storage.db import Database, create_episode, create_session, finish_episode
        from storage.db.operators import ensure_operator
        from storage.objectstore import open_object_store
        from storage.reconcile import reconcile_episode
        from storage.recording.provenance import read_provenance

        database, store = Database.open(self.url), open_object_store(self.store_url)
        ids = []
        try:
            for plan in plans:
                rng = np.random.default_rng(self.seed)
                self.seed += 1
                with database.transaction() as tx:
                    operator_id = None if plan.operator is None else ensure_operator(
                        tx, plan.operator).id
                    session = create_session(tx, task="pick_place", robot="xarm7_ability",
                                             mode=plan.mode, operator_id=operator_id)
                    episode = create_episode(tx, session.id, control_hz=20.0)
                    episode_id = str(episode.id)
                path = self.root / f"{episode_id}.mcap"
                meta = dataclasses.replace(synthetic_meta(episode_id, control_hz=20.0),
                                           mode=plan.mode, reset_options={"object_id": "cube"},
                                           joint_names=list(SPEC.action_joint_names))
                steps = _write(path, meta, plan, rng)
                key = f"recordings/{episode_id}.mcap"
                store.put_file(key, path)
                with database.transaction() as tx:
                    finish_episode(tx, episode_id, status=plan.status, step_count=steps,
                                   recording_key=key)
                    reconcile_episode(tx, episode_id, read_provenance(path))
                ids.append(episode_id)
        finally:
            database.close()
        self.episode_ids += ids
        return ids


def _write(path: Path, meta: object, plan: Plan, rng: np.random.Generator) -> int:
    from storage.recording import EpisodeRecorder

    controls = {"hold": _HOLD, "policy": _POLICY, "human": _HUMAN, "correction": _CORRECTION,
                "grasp": _GRASP, "handed_over": _HANDED_OVER, "carry": _CARRY}
    step = 0
    previous = None
    with EpisodeRecorder(path, meta, fsync=False) as recorder:  # type: ignore[arg-type]
        for count, who in plan.runs:
            if who == "correction" and previous == "policy":
                recorder.event("takeover", step, {"step": step, "window_start_step":
                                                  max(0, step - plan.window), "method": "button"})
            for _ in range(count):
                record = synthetic_step(step, rng, joints=len(SPEC.action_joint_names),
                                        points=64, env_state=False, control=controls[who])
                # the pick_place scene's fixture, so the shipped policy's inputs are all there
                record.object_poses["box"] = np.array([0.5, 0.1, 0.0, 1, 0, 0, 0], np.float32)
                recorder.write(record)
                step += 1
            previous = who
        recorder.close(plan.status)
    return step
