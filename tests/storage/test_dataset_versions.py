"""Dataset versions frozen from the index: what counts (whole successes, corrective segments with
their pre-intervention windows, never holds), the step counts by source, the filters, and a
content hash that repeats for the same data and changes with new data."""

from __future__ import annotations

from pathlib import Path

import pytest

from storage.dataset_versions import DatasetSpec, freeze_dataset, included_ranges
from storage.db import Database
from storage.db.datasets import dataset_episode_ids, resolve_dataset
from storage.errors import InvalidValueError, NotFoundError
from storage.objectstore import open_object_store
from tests.storage.autonomy_recordings import Plan, Storage

SPEC = DatasetSpec(task="pick_place", robot="xarm7_ability")
FAILED = Plan(status="failed", runs=((2, "hold"), (20, "policy"), (12, "correction"),
                                     (3, "hold"), (10, "policy")))


def _freeze(storage: Storage, spec: DatasetSpec = SPEC, name: str | None = None):
    database = Database.open(storage.url)
    try:
        return freeze_dataset(database, open_object_store(storage.store_url), spec, name)
    finally:
        database.close()


def test_included_ranges_take_corrections_and_windows_and_never_holds() -> None:
    sources = [(s, "hold") for s in range(2)] + [(s, "policy:task") for s in range(2, 22)] + [
        (s, "human:correction") for s in range(22, 30)] + [(s, "hold") for s in range(30, 33)]
    assert included_ranges(sources, [(17, 22)], True, "autonomy") == [(2, 30)]
    assert included_ranges(sources, [(17, 22)], False, "autonomy") == [(17, 30)]
    assert included_ranges(sources, [], False, "autonomy") == [(22, 30)]
    # a window reaching back over held steps takes only the policy's
    assert included_ranges(sources, [(0, 4)], False, "autonomy") == [(2, 4), (22, 30)]


def test_a_grasp_a_correction_asked_for_is_part_of_the_correction() -> None:
    sources = [(s, "policy:task") for s in range(10)] + [
        (s, "human:correction") for s in range(10, 14)] + [
        (s, "policy:grasp") for s in range(14, 20)] + [(s, "human:correction") for s in
                                                       range(20, 24)]
    assert included_ranges(sources, [(8, 10)], False, "autonomy") == [(8, 24)]
    # outside autonomy a grasp policy's steps serve a human's demonstration, not a correction
    grasp = [(s, "human") for s in range(6)] + [(s, "policy:grasp") for s in range(6, 12)]
    assert included_ranges(grasp, [], False, "assist-manual") == []
    assert included_ranges(grasp, [], True, "assist-manual") == [(0, 12)]


def test_a_version_holds_successes_whole_and_failures_corrective_part(tmp_path: Path) -> None:
    storage = Storage(tmp_path)
    success, failure = storage.record(Plan(), FAILED)
    storage.record(Plan(status="failed", runs=((2, "hold"), (20, "policy"))))  # nothing to learn
    result = _freeze(storage, name="round-1")
    dataset = result.dataset
    assert result.created and dataset.name == "round-1" and result.candidates == 3
    assert result.skipped == {"no corrective steps": 1}
    entries = {e["episode_id"]: e for e in dataset.manifest["episodes"]}
    assert entries[success]["reason"] == "episode" and entries[success]["ranges"] == [[2, 44]]
    assert entries[success]["steps_by_source"] == {"human:correction": 12, "policy:task": 30}
    assert entries[success]["pre_intervention_steps"] == 5
    # the failure: the 5 window steps before the take-over at step 22, the 12 corrective ones
    assert entries[failure]["reason"] == "correction"
    assert entries[failure]["ranges"] == [[17, 34]]
    assert entries[failure]["steps_by_source"] == {"human:correction": 12, "policy:task": 5}
    assert dataset.steps_by_source == {"human:correction": 24, "policy:task": 35}
    assert dataset.step_count == 59 and dataset.episode_count == 2
    assert dataset.manifest["totals"]["pre_intervention_steps"] == 10
    database = Database.open(storage.url)
    try:
        with database.read() as tx:
            assert {str(i) for i in dataset_episode_ids(tx, dataset.id)} == {success, failure}
            for reference in ("round-1", str(dataset.id), dataset.content_hash[:8]):
                assert resolve_dataset(tx, reference).id == dataset.id
            with pytest.raises(NotFoundError, match="tandem datasets list"):
                resolve_dataset(tx, "abc")
    finally:
        database.close()


def test_the_same_data_gives_the_same_hash_and_a_new_episode_a_new_one(tmp_path: Path) -> None:
    storage = Storage(tmp_path)
    storage.record(Plan(), FAILED)
    first = _freeze(storage)
    again = _freeze(storage, DatasetSpec(task="pick_place", robot="xarm7_ability",
                                         modes=("autonomy",)))  # asked differently, same data
    assert not again.created and again.dataset.id == first.dataset.id
    assert again.dataset.content_hash == first.dataset.content_hash
    storage.record(Plan())
    grown = _freeze(storage)
    assert grown.created and grown.dataset.content_hash != first.dataset.content_hash
    assert grown.dataset.episode_count == 3
    assert grown.dataset.name == f"pick_place-{grown.dataset.content_hash[:12]}"


def test_the_hash_changes_with_a_recording_or_a_window(tmp_path: Path) -> None:
    one, two = Storage(tmp_path / "a"), Storage(tmp_path / "b")
    one.record(FAILED)
    two.record(Plan(status="failed", runs=FAILED.runs, window=8))
    a, b = _freeze(one).dataset, _freeze(two).dataset
    assert a.manifest["episodes"][0]["ranges"] != b.manifest["episodes"][0]["ranges"]
    assert a.content_hash != b.content_hash


def test_filters_select_modes_operators_outcomes_and_time(tmp_path: Path) -> None:
    storage = Storage(tmp_path)
    auto_ann, = storage.record(Plan(operator="ann"))
    tele_bob, = storage.record(Plan(mode="teleop", runs=((2, "hold"), (30, "human")),
                                    operator="bob"))
    failed_bob, = storage.record(Plan(status="failed", operator="bob"))

    def members(**fields: object) -> set[str]:
        spec = DatasetSpec(task="pick_place", robot="xarm7_ability", **fields)  # type: ignore
        return {e["episode_id"] for e in _freeze(storage, spec).dataset.manifest["episodes"]}

    assert members() == {auto_ann, tele_bob, failed_bob}
    assert members(modes=("teleop",)) == {tele_bob}
    assert members(operators=("bob",)) == {tele_bob, failed_bob}
    assert members(operators=("ann", "bob"), modes=("autonomy",)) == {auto_ann, failed_bob}
    assert members(correction_outcomes=()) == {auto_ann, tele_bob}
    assert members(outcomes=(), correction_outcomes=("failed",)) == {failed_bob}
    database = Database.open(storage.url)
    with database.read() as tx:
        from storage.db import get_episode
        middle = get_episode(tx, tele_bob).started_at
    database.close()
    assert members(started_after=middle) == {tele_bob, failed_bob}
    assert members(started_before=middle) == {auto_ann}
    # the hook for index fields this module does not know: passed to EpisodeFilter as given
    assert members(where={"control_source": "human:correction"}) == {auto_ann, failed_bob}
    with pytest.raises(InvalidValueError, match="spec's own fields"):
        members(where={"task": "stack"})


def test_an_empty_selection_freezes_an_empty_version(tmp_path: Path) -> None:
    storage = Storage(tmp_path)
    dataset = _freeze(storage).dataset
    assert dataset.episode_count == 0 and dataset.step_count == 0
    assert dataset.steps_by_source == {}


def test_a_name_taken_by_other_data_is_a_conflict(tmp_path: Path) -> None:
    from storage.errors import ConflictError

    storage = Storage(tmp_path)
    storage.record(Plan())
    _freeze(storage, name="r1")
    storage.record(Plan())
    with pytest.raises(ConflictError, match="'r1'"):
        _freeze(storage, name="r1")
