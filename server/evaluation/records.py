"""Per-episode results of `tandem eval modes`, one JSON object per line, appended as they come.

An evaluation runs for an hour or more in real time; writing every episode the moment it ends
(and flushing) means an interrupted run loses at most the episodes in flight, and ``--resume``
plays only the (task, cell, seed) triples the file does not hold yet.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from clients.sim_operator.episode import EpisodeResult
from server.evaluation.cells import Cell
from server.evaluation.errors import EvaluationError

RECORD_VERSION = 1


@dataclass(frozen=True)
class EpisodeRecord:
    task: str
    cell: str
    mode: str
    device: str
    robot: str | None
    seed: int
    outcome: str
    reason: str | None
    success: bool
    wall_s: float
    """Operator's clock, episode start to the server's verdict: the time a person spends."""
    sim_time_s: float | None
    steps: int | None
    loop_overruns: int | None
    target_object: str | None
    session_id: str | None
    assist: dict[str, Any] = field(default_factory=dict)
    grasp_attempts: int = 0
    reset_s: float | None = None
    """Operator's clock, asking for the episode (reset or session start) to its start: the
    operator time between episodes (None in records written before it was kept)."""
    autonomy: dict[str, Any] = field(default_factory=dict)
    """``autonomy`` sessions (`tandem eval autonomy`): the episode's index in its session, every
    control change the server announced (``controls``) and the corrector's own account
    (``own_takeovers``, ``corrections``, ``hand_backs``)."""
    version: int = RECORD_VERSION

    @property
    def key(self) -> tuple[str, str, int]:
        return self.task, self.cell, self.seed

    @classmethod
    def from_result(cls, task: str, cell: Cell, robot: str | None, session_id: str | None,
                    result: EpisodeResult, expected_seed: int) -> EpisodeRecord:
        plan = result.plan
        seed = result.seed if result.seed is not None else expected_seed
        return cls(
            task=task, cell=cell.name, mode=cell.mode, device=cell.device, robot=robot,
            seed=seed, outcome=result.outcome, reason=result.reason, success=result.success,
            wall_s=round(result.wall_s, 3), sim_time_s=result.sim_time_s, steps=result.steps,
            loop_overruns=result.loop_overruns, target_object=result.target_object,
            session_id=session_id, grasp_attempts=plan.grasp_attempts,
            assist={"grasp_requests": plan.grasp_requests, "policy_grasps": plan.policy_grasps,
                    "switcher_handovers": plan.switcher_handovers,
                    "policy_lifts": plan.policy_lifts,
                    "policy_failures": list(plan.policy_failures),
                    "self_grasps": plan.self_grasps, "hand_grasps": plan.hand_grasps,
                    "hand_backs": plan.hand_backs},
            reset_s=None if result.reset_s is None else round(result.reset_s, 3),
            autonomy=({"episode": result.episode, "controls": result.controls,
                       "own_takeovers": list(plan.own_takeovers),
                       "corrections": plan.corrections,
                       "hand_backs": plan.corrector_hand_backs}
                      if cell.mode == "autonomy" else {}),
        )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EpisodeRecord:
        try:
            return cls(**data)
        except TypeError as exc:
            raise EvaluationError(f"not an episode record: {exc}") from None


class RecordFile:
    """Append-only JSONL of `EpisodeRecord`s (plus ``run_error`` lines, kept for the report)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.torn_lines = 0

    def load(self) -> tuple[list[EpisodeRecord], list[dict[str, Any]]]:
        """(episode records, run-error lines). A line that is not JSON — the write a kill cut
        short, with later runs appended after it — is skipped and counted in ``torn_lines``."""
        self.torn_lines = 0
        records: list[EpisodeRecord] = []
        errors: list[dict[str, Any]] = []
        if not self.path.exists():
            return records, errors
        for line in self.path.read_text().splitlines():
            if not line.strip():
                continue
            try:
                data = json.loads(line)
            except json.JSONDecodeError:
                self.torn_lines += 1
                continue
            if not isinstance(data, dict):
                raise EvaluationError(f"{self.path}: a line is not a JSON object")
            if data.get("kind") == "run_error":
                errors.append(data)
            else:
                records.append(EpisodeRecord.from_dict(data))
        return records, errors

    def append(self, record: EpisodeRecord) -> None:
        self._write(asdict(record))

    def append_run_error(self, task: str, cell: str, seeds: tuple[int, ...], error: str) -> None:
        self._write({"kind": "run_error", "task": task, "cell": cell, "seeds": list(seeds),
                     "error": error})

    def _write(self, data: dict[str, Any]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a+b") as handle:
            handle.seek(0, os.SEEK_END)
            if handle.tell() > 0:
                handle.seek(-1, os.SEEK_END)
                if handle.read(1) != b"\n":
                    handle.write(b"\n")  # end a line a kill tore, so this one stands alone
            handle.write((json.dumps(data) + "\n").encode())
            handle.flush()
            os.fsync(handle.fileno())
