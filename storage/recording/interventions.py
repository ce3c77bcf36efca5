"""Which recorded steps precede a take-over: the pre-intervention window (Sirius's convention).

A recording is append-only, so a take-over cannot go back and mark the steps before it. The
autonomy mode records a ``takeover`` event instead (`protocol.vocabulary.EventKind.TAKEOVER`)
at the first step that is not the policy's, carrying its window: ``window_start_step`` (the
first step of the last ``window_s`` seconds before it) and ``step``. Readers and exports derive
the per-step flag from the events (`pre_intervention_mask`): a step is pre-intervention when
``window_start_step <= episode_step < step`` for some take-over.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from protocol.vocabulary import EventKind
from storage.recording.step import EpisodeEvent


def takeover_windows(events: Iterable[EpisodeEvent]) -> list[tuple[int, int]]:
    """``(window_start_step, step)`` of every take-over, in the order recorded."""
    windows = []
    for event in events:
        if event.kind != EventKind.TAKEOVER:
            continue
        payload = event.payload
        step = int(payload.get("step", event.episode_step))
        windows.append((int(payload.get("window_start_step", step)), step))
    return windows


def pre_intervention_mask(episode_steps: np.ndarray, events: Iterable[EpisodeEvent]
                          ) -> np.ndarray:
    """(T,) bool: whether each recorded step (by its ``episode_step``) lies in a window."""
    steps = np.asarray(episode_steps, dtype=np.int64)
    mask = np.zeros(len(steps), dtype=bool)
    for start, end in takeover_windows(events):
        mask |= (steps >= start) & (steps < end)
    return mask
