"""The pre-intervention flag derived from the recording's ``takeover`` events."""

from __future__ import annotations

import numpy as np

from storage.recording.interventions import pre_intervention_mask, takeover_windows
from storage.recording.step import EpisodeEvent


def _event(kind: str, step: int, payload: dict[str, object]) -> EpisodeEvent:
    return EpisodeEvent(kind=kind, episode_step=step, wall_time_ns=0, payload=payload)


def test_each_takeover_marks_the_steps_of_its_window_before_it() -> None:
    events = [_event("control", 5, {}),
              _event("takeover", 5, {"step": 5, "window_start_step": 2}),
              _event("takeover", 12, {"step": 12, "window_start_step": 9})]
    assert takeover_windows(events) == [(2, 5), (9, 12)]
    steps = np.array([0, 1, 2, 3, 4, 5, 6, 8, 9, 10, 11, 12])  # step 7 was dropped
    assert pre_intervention_mask(steps, events).tolist() == [
        False, False, True, True, True, False, False, False, True, True, True, False]
    assert not pre_intervention_mask(steps, events[:1]).any()
