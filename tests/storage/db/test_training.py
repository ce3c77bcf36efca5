import pytest

from storage.db import (
    Database,
    TrainingRunStatus,
    create_dataset,
    create_training_run,
    finish_training_run,
    get_training_run,
    list_training_runs,
    register_policy_version,
    start_training_run,
)
from storage.errors import InvalidStateError, InvalidValueError
from tests.storage.db.helpers import at


def test_a_training_run_goes_queued_running_succeeded(database: Database) -> None:
    with database.transaction() as tx:
        dataset = create_dataset(tx, "round-1")
        base = register_policy_version(tx, kind="task:stack", checkpoint_key="ckpt/t1.pt")
        run = create_training_run(
            tx,
            policy_kind="task:stack",
            dataset_id=dataset.id,
            base_version_id=base.id,
            config={"epochs": 20},
        )
        assert run.status is TrainingRunStatus.QUEUED
        start_training_run(tx, run.id, at=at(0))
        produced = register_policy_version(
            tx, kind="task:stack", checkpoint_key="ckpt/t2.pt", parent_id=base.id
        )
        finish_training_run(
            tx,
            run.id,
            status="succeeded",
            metrics={"val_loss": 0.12},
            produced_version_id=produced.id,
            at=at(60),
        )
    with database.read() as tx:
        done = get_training_run(tx, run.id)
    assert done.status is TrainingRunStatus.SUCCEEDED
    assert (done.started_at, done.ended_at) == (at(0), at(60))
    assert done.metrics == {"val_loss": 0.12} and done.config == {"epochs": 20}
    assert (done.produced_version_id, done.base_version_id) == (produced.id, base.id)


def test_training_run_rules(database: Database) -> None:
    with database.transaction() as tx:
        dataset = create_dataset(tx, "d")
        grasp = register_policy_version(tx, kind="grasp", checkpoint_key="ckpt/g1.pt")
        with pytest.raises(InvalidValueError, match="not a switcher policy"):
            create_training_run(
                tx, policy_kind="switcher", dataset_id=dataset.id, base_version_id=grasp.id
            )
        run = create_training_run(tx, policy_kind="switcher", dataset_id=dataset.id)
        with pytest.raises(InvalidValueError, match="finishes as"):
            finish_training_run(tx, run.id, status="running")
        with pytest.raises(InvalidValueError, match="only a succeeded run"):
            finish_training_run(tx, run.id, status="failed", produced_version_id=grasp.id)
        with pytest.raises(InvalidValueError, match="not a switcher policy"):
            finish_training_run(tx, run.id, status="succeeded", produced_version_id=grasp.id)
        failed = finish_training_run(tx, run.id, status="failed", error="CUDA OOM")
        assert failed.error == "CUDA OOM"
        with pytest.raises(InvalidStateError, match="already finished"):
            finish_training_run(tx, run.id, status="cancelled")
        with pytest.raises(InvalidStateError, match="not queued"):
            start_training_run(tx, run.id)


def test_list_training_runs_newest_first_with_filters(database: Database) -> None:
    with database.transaction() as tx:
        dataset = create_dataset(tx, "d")
        first = create_training_run(tx, policy_kind="grasp", dataset_id=dataset.id)
        second = create_training_run(tx, policy_kind="switcher", dataset_id=dataset.id)
        third = create_training_run(tx, policy_kind="grasp", dataset_id=dataset.id)
        start_training_run(tx, third.id)
    with database.read() as tx:
        assert [r.id for r in list_training_runs(tx)] == [third.id, second.id, first.id]
        assert [r.id for r in list_training_runs(tx, policy_kind="grasp")] == [third.id, first.id]
        assert [r.id for r in list_training_runs(tx, status="running")] == [third.id]
        assert [r.id for r in list_training_runs(tx, limit=1)] == [third.id]
