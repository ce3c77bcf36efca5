"""The policies that retrain beside the task policy, where data of their own has accumulated
(`tandem retrain --also switcher,grasp`).

- **switcher**: its data is the ended ``assist-manual`` episodes in which the operator handed
  the grasp to the grasp policy (`policies.switcher.recorded`). When at least ``min_new`` of
  them were recorded since its newest registered version (all of them count when there is
  none), the default variant is retrained on every such episode, held to the gate `tandem
  train switcher` holds it to (`server.policies.versions.switcher_gate_refusal`; its
  ``--max-frame-error``, default Neural Teleop's 5.67 frames, is `switcher_max_frame_error`),
  and registered as the next ``switcher`` version (parent: that newest version), never
  promoted.
- **grasp**: it learns from synthesised grasps and their lift tests in simulation
  (`tandem train grasp`), not from recorded episodes, so no data of its own accumulates; it is
  reported as skipped, saying so.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

COMPANIONS = ("switcher", "grasp")
SWITCHER_MODE = "assist-manual"
DEFAULT_SWITCHER_MIN_NEW = 20


def retrain_companions(names: Sequence[str], database: Any, store: Any, task: str, robot: str,
                       *, switcher_min_new: int = DEFAULT_SWITCHER_MIN_NEW,
                       switcher_epochs: int | None = None,
                       switcher_max_frame_error: float | None = None,
                       progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """What each named companion did: registered (label, figures) or skipped (why)."""
    unknown = sorted(set(names) - set(COMPANIONS))
    if unknown:
        raise ValueError(f"unknown companion(s) {unknown}; known: {', '.join(COMPANIONS)}")
    out: dict[str, Any] = {}
    if "switcher" in names:
        out["switcher"] = _switcher(database, store, task, robot, switcher_min_new,
                                    switcher_epochs, switcher_max_frame_error, progress)
    if "grasp" in names:
        out["grasp"] = {"skipped": "the grasp policy learns from synthesised grasps and their "
                                   "lift tests (tandem train grasp), not from recorded "
                                   "episodes: no data of its own accumulates"}
    return out


def new_switcher_episodes(database: Any, task: str, robot: str) -> tuple[int, Any]:
    """(ended assist-manual episodes with a grasp-policy segment recorded since the newest
    switcher version, that version or None)."""
    from storage.db import EpisodeFilter, count_episodes, get_latest_policy_version
    from storage.db.vocabulary import ControlSource, EpisodeStatus

    ended = (EpisodeStatus.SUCCEEDED, EpisodeStatus.FAILED, EpisodeStatus.ABORTED,
             EpisodeStatus.INTERRUPTED)  # as policies.switcher.recorded reads them
    with database.read() as tx:
        latest = get_latest_policy_version(tx, "switcher")
        criteria = EpisodeFilter(task=task, robot=robot, mode=SWITCHER_MODE, status=ended,
                                 control_source=ControlSource.POLICY_GRASP,
                                 started_after=None if latest is None else latest.created_at,
                                 limit=None)
        return count_episodes(tx, criteria), (None if latest is None else
                                              (str(latest.id), latest.label))


def _switcher(database: Any, store: Any, task: str, robot: str, min_new: int,
              epochs: int | None, max_frame_error: float | None,
              progress: Callable[[str], None] | None) -> dict[str, Any]:
    from dataclasses import replace

    from policies.switcher.pipeline import train_and_evaluate
    from policies.switcher.recorded import recorded_switcher_episodes
    from policies.switcher.training import SwitcherTrainConfig
    from server.policies.versions import checkpoint_key, switcher_gate_refusal
    from storage.db import register_policy_version

    new, latest = new_switcher_episodes(database, task, robot)
    if new < min_new:
        return {"skipped": f"{new} new {SWITCHER_MODE} episodes with a hand-over since "
                           f"{latest[1] if latest else 'none was registered'}; retrains from "
                           f"{min_new}", "new_episodes": new}
    episodes = recorded_switcher_episodes(database, store, task=task, robot=robot,
                                          progress=progress)
    if len(episodes) < 2:
        return {"skipped": f"{len(episodes)} readable hand-over recordings", "new_episodes": new}
    config = SwitcherTrainConfig()
    config = config if epochs is None else replace(config, epochs=epochs)
    with tempfile.TemporaryDirectory(prefix="tandem-switcher-") as tmp:
        result, = train_and_evaluate(episodes, ("default",), config, Path(tmp), {
            "source": "storage", "mode": SWITCHER_MODE, "episodes": len(episodes)}, progress)
        from policies.switcher.evaluation import SEED_TABLE_III

        gate = SEED_TABLE_III["default"] if max_frame_error is None else max_frame_error
        refusal = switcher_gate_refusal(result.evaluation, gate)
        figures = {"new_episodes": new, "episodes": len(episodes),
                   "evaluation": result.evaluation, "train_seconds": round(result.train_seconds,
                                                                           1)}
        if refusal is not None:
            return {"skipped": f"not registered: {refusal}", **figures}
        path = Path(result.path)
        key = checkpoint_key("switcher", path)
        if not store.exists(key):
            store.put_file(key, path)
    with database.transaction() as tx:
        row = register_policy_version(
            tx, kind="switcher", checkpoint_key=key,
            metrics={"data": {"source": "storage", "mode": SWITCHER_MODE,
                              "episodes": len(episodes), "new_episodes": new},
                     "table_iii": {"default": result.evaluation}, "retrained_beside": task},
            parent_id=None if latest is None else latest[0])
        return {"label": row.label, "policy_version_id": str(row.id), "checkpoint_key": key,
                "parent": None if latest is None else latest[1], **figures}
