"""Where a policy and its corrector fail, object by object.

A success rate over 50 seeds hides that failures cluster on a few objects (a flat hull the
hand cannot cage); what a DAgger round can teach on an object depends on whether its
corrections there succeed. This module tallies both: per object, a policy's autonomous
successes over its evaluation seeds (`policy_by_object`, from per-seed outcomes), and a
collection round's episodes, successes, corrected episodes and corrected successes
(`collection_by_object`, from its episode records); `objects_table` puts a DAgger run's rounds
side by side (`tandem eval dagger --render`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from server.evaluation.records import EpisodeRecord

if TYPE_CHECKING:
    from server.evaluation.dagger import RoundResult

UNKNOWN_OBJECT = "?"
"""The object of a per-seed outcome written before outcomes named their object."""


@dataclass
class Tally:
    """Successes over attempts."""

    successes: int = 0
    episodes: int = 0

    def add(self, success: bool) -> None:
        self.successes += bool(success)
        self.episodes += 1

    @property
    def rate(self) -> float:
        return self.successes / self.episodes if self.episodes else 0.0

    def __str__(self) -> str:
        return f"{self.successes}/{self.episodes}"


@dataclass
class CollectionTally:
    """One object's episodes in a collection round: all of them, and those the corrector took
    over (``corrected``)."""

    all: Tally
    corrected: Tally

    def __str__(self) -> str:
        return f"{self.all} ({self.corrected})" if self.corrected.episodes else f"{self.all}"


def policy_by_object(outcomes: Iterable[Mapping[str, object]]) -> dict[str, Tally]:
    """Successes per object from per-seed outcomes (``object_id``, ``success``), weakest first
    (then by name)."""
    tallies: dict[str, Tally] = {}
    for outcome in outcomes:
        name = str(outcome.get("object_id") or UNKNOWN_OBJECT)
        tallies.setdefault(name, Tally()).add(bool(outcome.get("success")))
    return dict(sorted(tallies.items(), key=lambda item: (item[1].rate, item[0])))


def collection_by_object(records: Iterable[EpisodeRecord]) -> dict[str, CollectionTally]:
    """Per target object: the round's episodes and successes, and those of the episodes the
    corrector took over at least once."""
    tallies: dict[str, CollectionTally] = {}
    for record in records:
        name = record.target_object or UNKNOWN_OBJECT
        tally = tallies.setdefault(name, CollectionTally(Tally(), Tally()))
        tally.all.add(record.success)
        if int(record.autonomy.get("corrections") or 0) > 0:
            tally.corrected.add(record.success)
    return tallies


def objects_table(collections: Sequence[Mapping[str, CollectionTally]],
                  policies: Sequence[Mapping[str, Tally] | None]) -> str:
    """A markdown table, one row per object: each round's collection (successes / episodes, and
    in brackets those of the corrected episodes), then each round's policy on the evaluation
    seeds (``policies[r]``: round r's, round 0 the start; None where its per-seed outcomes were
    not kept). Rows go weakest first, by the collections' success over all rounds."""
    names: set[str] = set()
    for table in [*collections, *(p for p in policies if p is not None)]:
        names.update(table)

    def overall(name: str) -> tuple[float, str]:  # never collected on: last
        rounds = [table[name].all for table in collections if name in table]
        episodes = sum(t.episodes for t in rounds)
        return (sum(t.successes for t in rounds) / episodes if episodes else 2.0, name)

    header = (["object"] + [f"round {r} collection (corrected)"
                            for r in range(1, len(collections) + 1)]
              + [f"policy {r}" for r in range(len(policies))])
    lines = ["| " + " | ".join(header) + " |", "|---|" + "---:|" * (len(header) - 1)]
    for name in sorted(names, key=overall):
        cells = [str(table[name]) if name in table else "–" for table in collections]
        cells += ["–" if table is None else str(table.get(name, "–")) for table in policies]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def dagger_objects_table(out_dir: Path, results: Sequence[RoundResult]) -> str:
    """`objects_table` of a DAgger run in `out_dir`: its rounds' collection records
    (``round_<r>.jsonl``) and the per-seed outcomes of each round's promoted policy on the
    report seeds (``dagger.json``)."""
    from server.evaluation.records import RecordFile

    collections = []
    for result in results:
        if result.round < 1:
            continue
        records, _ = RecordFile(out_dir / f"round_{result.round}.jsonl").load()
        collections.append(collection_by_object(records))
    policies = [policy_by_object(r.promoted.per_seed)
                if r.promoted is not None and r.promoted.per_seed else None for r in results]
    return objects_table(collections, policies)
