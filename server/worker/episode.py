"""Episode bookkeeping inside the worker: index, seed, steps, and when an episode is over."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field

from protocol.vocabulary import EpisodeOutcome
from server.worker.events import Outcome, ResetOptions
from server.worker.messages import WorkerConfig
from server.worker.rewind import RewindLink

# INTERRUPTED: a crash cut the episode short and nobody decided how it ended (here: the server
# vanished); the recording and the index say the same word (docs/architecture.md, "After a
# crash").


@dataclass
class Episode:
    index: int
    seed: int
    steps: int = 0
    started_wall: float = field(default_factory=time.time)
    outcome: Outcome | None = None
    reason: str | None = None
    rewound_from: RewindLink | None = None
    """A branch a rewind started: the episode it continues and the step it restarts at."""

    @property
    def active(self) -> bool:
        return self.outcome is None

    def finish(self, outcome: Outcome, reason: str | None) -> None:
        self.outcome, self.reason = outcome, reason


@dataclass(frozen=True)
class EpisodeResets:
    """Which scene each episode of a session resets to: its seed and its env reset options."""

    seed: int
    split_options: ResetOptions
    """The session's object split, unless a reset names its own object or split."""
    camera_options: ResetOptions
    """The session's camera jitter, whatever a reset chose."""

    @classmethod
    def of(cls, config: WorkerConfig) -> EpisodeResets:
        return cls(config.seed,
                   {"object_split": config.object_split} if config.object_split else {},
                   {"camera_jitter": config.camera_jitter} if config.camera_jitter else {})

    def seed_for(self, index: int) -> int:
        return self.seed + index

    def options(self, chosen: Mapping[str, str | float | int] | None = None) -> ResetOptions:
        """An episode's env reset options. A reset that names an object or split replaces the
        session's split, never mixes with it (a train object under the session's held-out split
        would be refused); the session's camera jitter applies whatever the reset chose."""
        return {**(chosen or self.split_options), **self.camera_options}


def task_outcome(success: bool, failure: str | None, sim_time: float, time_limit_s: float
                 ) -> tuple[Outcome, str] | None:
    """The outcome the task itself decides after a step, or None while the episode goes on."""
    if success:
        return EpisodeOutcome.SUCCEEDED, "task_success"
    if failure is not None:
        return EpisodeOutcome.FAILED, failure
    if sim_time >= time_limit_s:
        return EpisodeOutcome.FAILED, "timeout"
    return None
