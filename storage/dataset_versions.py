"""Datasets as versions: training data frozen from the index by filters, with a content hash.

A version is what a retraining round learns from (issue 27, item 1): the **whole** of every
episode whose outcome is one of ``outcomes`` (default ``succeeded``: the demonstrations, and the
autonomy episodes that reached the goal with or without help), plus, from episodes that ended
otherwise (default ``failed``, ``aborted``, ``interrupted``), only their **corrective segments**
(steps under ``human:correction``, and in ``autonomy`` the ``policy:grasp`` steps of the grasps
a correction handed to the grasp policy: `protocol.vocabulary.is_correction_step`) with each
take-over's **pre-intervention window** (the policy's steps the recording's ``takeover`` event
marks, `storage.recording.interventions`).
Steps under ``hold`` never count: holding still is the server's safety rule, not behaviour.
Rewound branches (status ``rewound``) are in neither list, so they never join a version unless
asked for by name.

Freezing reads each candidate's recording once (from the object store) for its SHA-256, its
per-step sources and its take-over events; the version stores its manifest (per episode: the
recording key and digest, the step ranges included, in ``episode_step`` numbers, and why) and
its step counts by source. The **content hash** is the SHA-256 of the manifest's canonical JSON
(task, robot and the per-episode entries, in id order): the filter that found them is kept
beside it, not in it, so two freezes of the same data give the same hash however they were
asked for, and a new episode, a changed recording or another window gives a new one. Freezing
what is already frozen returns the existing version.

The selection runs through `storage.db.filters.EpisodeFilter` (per mode and operator); extra
filter fields go through ``where`` unchanged, so a field the index gains later (the review
state) selects versions with no change here.
"""

from __future__ import annotations

import hashlib
import json
import tempfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from storage.db import Database, EpisodeFilter, list_episodes
from storage.db.datasets import create_dataset_version, find_dataset_by_hash
from storage.db.models import Dataset, EpisodeRow
from storage.db.vocabulary import ControlSource, is_correction_step
from storage.errors import ConflictError, InvalidValueError
from storage.objectstore import ObjectStore
from storage.recording.interventions import takeover_windows
from storage.recording.reader import iter_step_provenance, read_events

Progress = Callable[[str], None]
MANIFEST_FORMAT = 1  # in the hash: a change to what a manifest says is a new version
WHOLE, CORRECTION = "episode", "correction"  # why an episode is in a version
WHOLE_OUTCOMES = ("succeeded",)
CORRECTION_OUTCOMES = ("failed", "aborted", "interrupted")
_HOLD = ControlSource.HOLD.value


@dataclass(frozen=True)
class DatasetSpec:
    """What to freeze: the episodes' task, robot, modes, operators and start-time range, whose
    outcomes count whole, and whose corrective segments count."""

    task: str
    robot: str
    modes: tuple[str, ...] = ()  # empty: every mode
    operators: tuple[str, ...] = ()  # operator names; empty: everyone's
    started_after: datetime | None = None
    started_before: datetime | None = None
    outcomes: tuple[str, ...] = WHOLE_OUTCOMES
    correction_outcomes: tuple[str, ...] = CORRECTION_OUTCOMES
    where: Mapping[str, Any] = field(default_factory=dict)  # more EpisodeFilter fields

    def filters(self) -> list[EpisodeFilter]:
        """One `EpisodeFilter` per (mode, operator) pair; their union is the candidates."""
        base = {k: v for k, v in self.where.items()}
        reserved = {"task", "robot", "mode", "operator", "status", "limit", "offset", "sort"}
        if reserved & set(base):
            raise InvalidValueError(f"where cannot set {sorted(reserved & set(base))}: they are "
                                    "the spec's own fields")
        statuses = tuple(dict.fromkeys((*self.outcomes, *self.correction_outcomes)))
        out = []
        for mode in self.modes or (None,):
            for operator in self.operators or (None,):
                out.append(EpisodeFilter.from_mapping({
                    **base, "task": self.task, "robot": self.robot, "mode": mode,
                    "operator": operator, "status": statuses, "started_after":
                    self.started_after, "started_before": self.started_before,
                    "sort": "started_at", "limit": None}))
        return out

    def to_dict(self) -> dict[str, Any]:
        """The spec as JSON (the version's ``filter``)."""
        return {"task": self.task, "robot": self.robot, "modes": list(self.modes),
                "operators": list(self.operators),
                "started_after": _iso(self.started_after),
                "started_before": _iso(self.started_before), "outcomes": list(self.outcomes),
                "correction_outcomes": list(self.correction_outcomes),
                "where": {k: str(v) for k, v in self.where.items()}}


@dataclass(frozen=True)
class EpisodeEntry:
    """One episode of a version: its recording, and the steps of it that count."""

    episode_id: str
    recording_key: str
    recording_sha256: str
    recorded_steps: int  # step messages in the file
    reason: str  # WHOLE or CORRECTION
    ranges: list[tuple[int, int]]  # [start, end) in episode_step numbers, sorted, disjoint
    steps_by_source: dict[str, int]  # included steps (hold never)
    pre_intervention_steps: int  # of those, inside a take-over's window

    def as_dict(self) -> dict[str, Any]:
        return {"episode_id": self.episode_id, "recording_key": self.recording_key,
                "recording_sha256": self.recording_sha256,
                "recorded_steps": self.recorded_steps, "reason": self.reason,
                "ranges": [list(r) for r in self.ranges],
                "steps_by_source": dict(sorted(self.steps_by_source.items())),
                "pre_intervention_steps": self.pre_intervention_steps}


@dataclass(frozen=True)
class FreezeResult:
    """The version, and whether this freeze created it (False: the same data was frozen)."""

    dataset: Dataset
    created: bool
    candidates: int  # episodes the filters found
    skipped: dict[str, int]  # episodes left out, by why


def freeze_dataset(database: Database, store: ObjectStore, spec: DatasetSpec,
                   name: str | None = None, description: str | None = None,
                   progress: Progress | None = None) -> FreezeResult:
    """Freeze the version `spec` selects now (or find the identical one frozen before)."""
    with database.read() as tx:
        rows = _candidates(tx, spec)
    entries: list[EpisodeEntry] = []
    skipped: dict[str, int] = {}
    with tempfile.TemporaryDirectory(prefix="tandem-freeze-") as tmp:
        for n, row in enumerate(rows, start=1):
            entry, why = _entry(row, spec, store, Path(tmp))
            if entry is None:
                skipped[why] = skipped.get(why, 0) + 1
            else:
                entries.append(entry)
            if progress is not None and (n % 10 == 0 or n == len(rows)):
                progress(f"recordings read {n}/{len(rows)}: {len(entries)} episodes in")
    manifest = build_manifest(spec.task, spec.robot, entries)
    digest = content_hash(manifest)
    totals = manifest["totals"]
    try:
        with database.transaction() as tx:
            existing = find_dataset_by_hash(tx, digest)
            if existing is not None:
                return FreezeResult(existing, False, len(rows), skipped)
            dataset = create_dataset_version(
                tx, name or f"{spec.task}-{digest[:12]}", content_hash=digest, task=spec.task,
                robot=spec.robot, manifest=manifest, steps_by_source=totals["steps_by_source"],
                step_count=totals["steps"], criteria=spec.to_dict(),
                episode_ids=[e.episode_id for e in entries], description=description)
            return FreezeResult(dataset, True, len(rows), skipped)
    except ConflictError:
        # Another freeze of the same data committed first (two servers' jobs): that version
        # is this one. Anything else (the name is taken by other data) is the caller's to fix.
        with database.read() as tx:
            existing = find_dataset_by_hash(tx, digest)
        if existing is None:
            raise
        return FreezeResult(existing, False, len(rows), skipped)


def build_manifest(task: str, robot: str, entries: Iterable[EpisodeEntry]) -> dict[str, Any]:
    """The manifest of `entries` (in episode-id order) with its totals."""
    ordered = sorted(entries, key=lambda e: e.episode_id)
    by_source: dict[str, int] = {}
    for entry in ordered:
        for source, count in entry.steps_by_source.items():
            by_source[source] = by_source.get(source, 0) + count
    return {
        "format": MANIFEST_FORMAT, "task": task, "robot": robot,
        "episodes": [e.as_dict() for e in ordered],
        "totals": {"episodes": len(ordered), "steps": sum(by_source.values()),
                   "steps_by_source": dict(sorted(by_source.items())),
                   "pre_intervention_steps": sum(e.pre_intervention_steps for e in ordered),
                   "by_reason": {reason: sum(e.reason == reason for e in ordered)
                                 for reason in (WHOLE, CORRECTION)}},
    }


def content_hash(manifest: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of the manifest's canonical JSON, totals left out (they follow from it)."""
    body = {k: v for k, v in manifest.items() if k != "totals"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode()).hexdigest()


def included_ranges(sources: Sequence[tuple[int, str]], windows: Iterable[tuple[int, int]],
                    whole: bool, mode: str) -> list[tuple[int, int]]:
    """The [start, end) ranges of episode_step numbers that count: every non-hold step of a
    whole episode; else the corrective steps (of a `mode` episode) and each take-over's
    window. `sources` are (episode_step, control source) in file order."""
    if whole:
        keep = [step for step, source in sources if source != _HOLD]
    else:
        present = {step: source for step, source in sources}
        wanted = {step for step, source in sources if is_correction_step(mode, source)}
        for start, end in windows:
            wanted.update(s for s in range(start, end) if present.get(s, _HOLD) != _HOLD)
        keep = sorted(wanted)
    return _runs(keep)


def _runs(steps: Sequence[int]) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    for step in steps:
        if out and out[-1][1] == step:
            out[-1] = (out[-1][0], step + 1)
        else:
            out.append((step, step + 1))
    return out


def _candidates(tx: Any, spec: DatasetSpec) -> list[EpisodeRow]:
    seen: dict[Any, EpisodeRow] = {}
    for criteria in spec.filters():
        for row in list_episodes(tx, criteria):
            seen.setdefault(row.id, row)
    return sorted(seen.values(), key=lambda r: (r.started_at, str(r.id)))


def _entry(row: EpisodeRow, spec: DatasetSpec, store: ObjectStore, tmp: Path
           ) -> tuple[EpisodeEntry | None, str]:
    whole = row.status.value in spec.outcomes
    if not whole and row.status.value not in spec.correction_outcomes:
        return None, f"status {row.status.value}"
    if not row.recording_key:
        return None, "no recording"
    local = store.get_file(row.recording_key, tmp / f"{row.id}.mcap")
    try:
        digest = hashlib.sha256(local.read_bytes()).hexdigest()
        sources = [(p.episode_step, p.control_source) for p in iter_step_provenance(local)]
        windows = takeover_windows(read_events(local, "takeover"))
    finally:
        local.unlink(missing_ok=True)
    ranges = included_ranges(sources, windows, whole, row.mode)
    if not ranges:
        return None, "no corrective steps" if not whole else "no step a human or policy drove"
    inside = _membership(ranges)
    by_source: dict[str, int] = {}
    for step, source in sources:
        if inside(step):
            by_source[source] = by_source.get(source, 0) + 1
    source_of = dict(sources)
    pre = len({s for start, end in windows for s in range(start, end) if inside(s)
               and source_of.get(s) not in (None, _HOLD)
               and not is_correction_step(row.mode, source_of[s])})
    return EpisodeEntry(str(row.id), row.recording_key, digest, len(sources),
                        WHOLE if whole else CORRECTION, ranges, by_source, pre), "in"


def _membership(ranges: Sequence[tuple[int, int]]) -> Callable[[int], bool]:
    return lambda step: any(start <= step < end for start, end in ranges)


def _iso(moment: datetime | None) -> str | None:
    return None if moment is None else moment.isoformat()
