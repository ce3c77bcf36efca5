"""Episode bookkeeping inside the worker: index, seed, steps, and when an episode is over."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

# Outcomes use the storage vocabulary (storage.db.vocabulary.EpisodeStatus). INTERRUPTED: a
# crash cut the episode short and nobody decided how it ended (here: the server vanished); the
# recording and the index say the same word (docs/architecture.md, "After a crash").
SUCCEEDED, FAILED, ABORTED = "succeeded", "failed", "aborted"
INTERRUPTED = "interrupted"


@dataclass
class Episode:
    index: int
    seed: int
    steps: int = 0
    started_wall: float = field(default_factory=time.time)
    outcome: str | None = None
    reason: str | None = None

    @property
    def active(self) -> bool:
        return self.outcome is None

    def finish(self, outcome: str, reason: str | None) -> None:
        self.outcome, self.reason = outcome, reason


def task_outcome(success: bool, failure: str | None, sim_time: float, time_limit_s: float
                 ) -> tuple[str, str] | None:
    """The outcome the task itself decides after a step, or None while the episode goes on."""
    if success:
        return SUCCEEDED, "task_success"
    if failure is not None:
        return FAILED, failure
    if sim_time >= time_limit_s:
        return FAILED, "timeout"
    return None
