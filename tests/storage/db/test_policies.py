import threading

import pytest

from storage.db import (
    Database,
    find_policy_version,
    get_latest_policy_version,
    get_policy_version,
    list_policy_versions,
    register_policy_version,
    registered_version,
)
from storage.errors import InvalidValueError, NotFoundError


def test_versions_count_up_per_kind(database: Database) -> None:
    with database.transaction() as tx:
        assert get_latest_policy_version(tx, "grasp") is None
        g1 = register_policy_version(
            tx, kind="grasp", checkpoint_key="ckpt/g1.pt", metrics={"success": 0.4}
        )
        s1 = register_policy_version(tx, kind="switcher", checkpoint_key="ckpt/s1.pt")
        g2 = register_policy_version(
            tx,
            kind="grasp",
            checkpoint_key="ckpt/g2.pt",
            metrics={"success": 0.52},
            parent_id=g1.id,
        )
    assert (g1.version, s1.version, g2.version) == (1, 1, 2)
    assert g2.label == "grasp@2" and g2.parent_id == g1.id
    with database.read() as tx:
        latest = get_latest_policy_version(tx, "grasp")
        assert latest is not None and latest.id == g2.id and latest.metrics == {"success": 0.52}
        assert find_policy_version(tx, "grasp", 1).checkpoint_key == "ckpt/g1.pt"
        assert get_policy_version(tx, s1.id).kind == "switcher"
        assert [v.label for v in list_policy_versions(tx)] == ["grasp@1", "grasp@2", "switcher@1"]
        assert [v.label for v in list_policy_versions(tx, kind="switcher")] == ["switcher@1"]
        with pytest.raises(NotFoundError, match="grasp@3"):
            find_policy_version(tx, "grasp", 3)


def test_bad_versions_are_refused(database: Database) -> None:
    with database.transaction() as tx:
        grasp = register_policy_version(tx, kind="grasp", checkpoint_key="ckpt/g1.pt")
        with pytest.raises(InvalidValueError, match="not a task:stack policy"):
            register_policy_version(tx, kind="task:stack", checkpoint_key="c", parent_id=grasp.id)
        with pytest.raises(InvalidValueError, match="checkpoint_key"):
            register_policy_version(tx, kind="grasp", checkpoint_key="")
        with pytest.raises(InvalidValueError, match="policy kind"):
            register_policy_version(tx, kind="Grasp Policy", checkpoint_key="c")


def test_concurrent_registrations_get_distinct_numbers(database: Database) -> None:
    # Two trainers finishing at once must not both become version N (nor fail).
    errors: list[BaseException] = []

    def register(n: int) -> None:
        try:
            for k in range(3):
                with database.transaction() as tx:
                    register_policy_version(tx, kind="task:stack", checkpoint_key=f"c/{n}-{k}")
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=register, args=(n,)) for n in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    with database.read() as tx:
        numbers = [v.version for v in list_policy_versions(tx, kind="task:stack")]
    assert numbers == list(range(1, 13))


def test_a_label_names_its_registered_version_or_nothing(database: Database) -> None:
    with database.transaction() as tx:
        task = register_policy_version(tx, kind="task_pick_place", checkpoint_key="ckpt/t1.pt")
        found = registered_version(tx, "task_pick_place@1")
        assert found is not None and found.id == task.id
        for label in ("task_pick_place@2", "task_pick_place@shipped+ba866b48", "grasp@1",
                      "task_pick_place", "@1", "", None):
            assert registered_version(tx, label) is None, label
