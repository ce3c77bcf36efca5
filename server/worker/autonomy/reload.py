"""A newly promoted task policy, loaded beside the control loop for the session's next episode.

The server tells a running autonomy session when its task's promoted version changes
(`server.sessions.policy_refresh`, a `PolicyUpdate`). Loading a checkpoint (an ensemble of
networks) takes longer than a control period, so it happens on a thread of its own; the mode
takes the loaded policy at its next `begin_episode` (between episodes, never mid-episode) and
its steps and episode events record the new label from then on. A version that fails to load is
logged and the session keeps the one it runs; a newer update supersedes one still loading.
"""

from __future__ import annotations

import logging
import threading

from server.worker.autonomy.loading import LoadedTaskPolicy, load_task_policy
from server.worker.messages import PolicyUpdate

log = logging.getLogger("tandem.worker")


class PolicyReloader:
    def __init__(self, mode: str, task: str, robot: str) -> None:
        self.mode, self.task, self.robot = mode, task, robot
        self._lock = threading.Lock()
        self._generation = 0
        self._ready: LoadedTaskPolicy | None = None
        self.failures: list[str] = []

    def offer(self, update: PolicyUpdate) -> threading.Thread:
        """Start loading `update` (a ``task`` policy) on a thread; returns the thread."""
        with self._lock:
            self._generation += 1
            generation = self._generation

        def load() -> None:
            try:
                loaded = load_task_policy(self.mode, self.task, self.robot, update.checkpoint,
                                          update.label)
            except Exception as exc:  # the session keeps running what it runs
                log.warning("could not load %s (%s); keeping the current task policy: %s",
                            update.label, update.checkpoint, exc)
                with self._lock:
                    self.failures.append(f"{update.label}: {exc}")
                return
            with self._lock:
                if generation == self._generation:
                    self._ready = loaded
            log.info("loaded %s; it runs from the next episode", update.label)

        thread = threading.Thread(target=load, name="task-policy-reload", daemon=True)
        thread.start()
        return thread

    def take(self) -> LoadedTaskPolicy | None:
        """The policy loaded since the last call, once (None: nothing new is ready)."""
        with self._lock:
            ready, self._ready = self._ready, None
            return ready
