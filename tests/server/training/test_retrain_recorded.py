"""The loop on real recordings: autonomy episodes recorded by the session worker (the real
simulator, the real task policy driving, an operator taking over, correcting and handing back)
are indexed as the server indexes a closed recording, frozen as a dataset version and retrained
on, fine-tuned from the very policy that drove them (registered as the current version)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from server.cli import main as tandem
from server.policies.versions import register_checkpoint
from sim.workcell import Workcell
from storage.db import Database
from storage.objectstore import open_object_store
from tests.server.worker.autonomy.session import index_corrected_episodes
from tests.storage.autonomy_recordings import Storage

pytestmark = pytest.mark.slow



@pytest.fixture(scope="module")
def pick_place() -> Iterator[Workcell]:
    cell = Workcell("pick_place")
    yield cell
    cell.close()


def test_retrain_on_recorded_corrections_fine_tunes_the_policy_that_drove(
        pick_place: Workcell, task_checkpoint: Path, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    storage = Storage(tmp_path / "data")
    database, store = Database.open(storage.url), open_object_store(storage.store_url)
    try:
        current = register_checkpoint(database, store, "task_pick_place", task_checkpoint,
                                      promote=True)  # what sessions run: the current version
        index_corrected_episodes(database, store, pick_place, task_checkpoint, tmp_path)
    finally:
        database.close()

    assert tandem(["datasets", "freeze", "--name", "round-1", "--json", *storage.args()]) == 0
    frozen = json.loads(capsys.readouterr().out)
    # each ended by command (aborted): its 9 corrective steps and its 10-step (0.5 s) window
    assert frozen["episodes"] == 3 and frozen["by_reason"] == {"episode": 0, "correction": 3}
    assert frozen["steps_by_source"] == {"human:correction": 27, "policy:task": 30}
    assert frozen["pre_intervention_steps"] == 30

    code = tandem(["retrain", "--dataset", frozen["content_hash"][:10], "--epochs", "2",
                   "--min-steps", "50", "--dagger-weight", "1", *storage.args()])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    result = json.loads(captured.out.strip().splitlines()[-1])
    assert result["label"] == "task_pick_place@2" and result["parent"] == current.label
    sampling = result["metrics"]["sampling"]
    assert sampling["steps"]["intervention"] + sampling["steps"]["pre_intervention"] == (
        result["metrics"]["train_steps"])
    assert sampling["mass"]["intervention"] == pytest.approx(0.5)
    assert sampling["with_proposal"] == sampling["steps"]["intervention"]  # the DAgger labels
    assert result["metrics"]["final_loss"]["dagger"] >= 0.0
