"""`tandem eval dagger`, two short rounds through a real server and its scheduler: corrections
collected, a dataset frozen, a job retrains, gates and promotes, and the next round's sessions
run the promoted version."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


@pytest.mark.slow
def test_two_short_rounds_collect_retrain_promote_and_the_next_round_runs_it(tmp_path: Path
                                                                            ) -> None:
    out = tmp_path / "dagger"
    tiny = ["--epochs", "1", "--min-episodes", "1", "--min-steps", "10"]
    command = [sys.executable, "-m", "server.cli", "eval", "dagger", "--rounds", "2",
               "--episodes", "2", "--block", "2", "--seeds", "22000", "--gate-seeds", "23000",
               "--max-steps", "100", "--out", str(out),
               *[f"--retrain-arg={arg}" for arg in tiny]]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=1500)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "| round | policy the round ends with | **autonomous success**" in done.stdout
    rounds = json.loads((out / "dagger.json").read_text())
    assert [r["round"] for r in rounds] == [0, 1, 2]
    assert rounds[0]["promoted"]["label"].startswith("task_pick_place@shipped")
    hashes = []
    for first, second in zip(rounds[1:], rounds[2:] + [None], strict=False):
        job, dataset = first["job"], first["dataset"]
        assert job["status"] == "succeeded" and job["dataset_id"] == dataset["id"]
        hashes.append(dataset["content_hash"])
        assert first["arm"]["episodes"] == 1 and first["promoted"]["episodes"] == 1
        assert (first["weighting"], first["arm_weighting"]) == ("iwr", "uniform")
        assert first["collected"]["episodes"] == 2
        if second is not None and job["promoted"]:
            # The next round's sessions run what this round's job promoted.
            assert set(second["collected"]["policy_versions_ran"]) == {
                first["promoted"]["label"]}
    assert hashes[0] != hashes[1]  # round 2's version holds round 1's data and more
    assert rounds[2]["dataset"]["episodes"] > rounds[1]["dataset"]["episodes"]
    assert (out / "dagger.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The index links each policy-driven segment to the registered version that drove it: the
    # shipped policy (round 1) has no row, a promoted version (round 2) has.
    linked = _segment_versions(out / "server" / "tandem.db")
    expected = {first["promoted"]["label"] for first in rounds[1:2]
                if first["job"]["promoted"]}
    assert linked == expected, (linked, expected)


def _segment_versions(database_path: Path) -> set[str]:
    """The labels of the versions the ``policy:task`` segments of the index point at."""
    from sqlalchemy import select

    from storage.db import Database, get_policy_version
    from storage.db.models import ControlSegment

    with Database.open(f"sqlite:///{database_path}") as database, database.read() as tx:
        ids = set(tx.scalars(select(ControlSegment.policy_version_id).where(
            ControlSegment.source == "policy:task")))
        return {get_policy_version(tx, i).label for i in ids if i is not None}
