"""The worker's episode recordings: `storage.recording.EpisodeRecorder`, kept off the loop.

`EpisodeRecorder.write` is already non-blocking and bounded; its `close` drains and fsyncs, which
can take a while, so recordings are closed on a thread of their own and the loop goes on.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from storage.recording import EpisodeMeta, EpisodeRecorder, RecordingSummary, StepRecord

log = logging.getLogger(__name__)


def flatten_env_state(state: dict[str, Any], prefix: str = "") -> dict[str, np.ndarray]:
    """`Workcell.save_state()["sim"]` (nested dicts of arrays) as ``{"actors/box": array}``."""
    flat: dict[str, np.ndarray] = {}
    for key, value in state.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten_env_state(value, f"{name}/"))
        else:
            flat[name] = np.asarray(value)
    return flat


class EpisodeRecording:
    def __init__(self, directory: Path, meta: EpisodeMeta) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        self.path = directory / f"{meta.episode_id}.mcap"
        self._recorder = EpisodeRecorder(self.path, meta)
        self.episode_id = meta.episode_id

    def write(self, step: StepRecord) -> bool:
        return self._recorder.write(step)

    def event(self, kind: str, step: int, payload: dict[str, Any] | None = None) -> None:
        self._recorder.event(kind, step, payload)

    @property
    def steps_dropped(self) -> int:
        return self._recorder.steps_dropped

    def close_in_background(
        self,
        outcome: str,
        reason: str | None,
        final_env_state: dict[str, np.ndarray] | None,
        on_done: Callable[[RecordingSummary | None, str | None], None],
    ) -> threading.Thread:
        def close() -> None:
            try:
                summary = self._recorder.close(outcome, final_env_state=final_env_state,
                                               failure_reason=reason)
            except Exception as exc:  # the partial file stays for recover_interrupted
                log.exception("closing recording %s failed", self.path)
                on_done(None, f"{type(exc).__name__}: {exc}")
                return
            on_done(summary, None)

        thread = threading.Thread(target=close, name=f"close-{self.episode_id}", daemon=True)
        thread.start()
        return thread
