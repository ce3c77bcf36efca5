"""What the assisted-mode tests share: one real `tandem serve` for the whole test session, and
one Table I run on it, played once, that the quality-floor tests count and the end-to-end tests
read the recordings of.

The Table I run is what `tandem eval modes --tasks pick_place --cells
assist-manual-vr,assist-neural-vr --episodes 8 --seed 0 --concurrency 2 --block 8` plays: the
simulated expert operators of both assisted VR cells on the same fixed seeds, with the command's
default habits (press, or hold for the switcher, with the open hand over the object), through
`server.evaluation.harness.run_modes_eval`. Every seed is played once, whatever its outcome; the
tests count over all of them (nothing is replayed until it passes).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from server.launcher import ServerProcess

TABLE_I_CELLS = ("assist-manual-vr", "assist-neural-vr")
TABLE_I_FIRST_SEED = 0
TABLE_I_EPISODES = 8
"""Seeds 0-7 of pick_place, every one played in both cells: 16 episodes in ~100 s, two sessions
at once (a session runs in real time, ~11 s an episode)."""


@pytest.fixture(scope="session")
def assisted_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    process = ServerProcess(tmp_path_factory.mktemp("tandem-assisted"),
                            env={"TANDEM_MAX_LIVE_SESSIONS": "8"})
    with process.running():
        yield process


@dataclass(frozen=True)
class TableIRun:
    """The records and report of the shared Table I run."""

    records: list[Any]  # server.evaluation.records.EpisodeRecord
    report: dict[str, Any]  # server.evaluation.report.modes_report
    run_errors: list[dict]
    seconds: float
    data_dir: Path

    def cell(self, name: str) -> list[Any]:
        """The cell's records, by seed."""
        return sorted((r for r in self.records if r.cell == name), key=lambda r: r.seed)

    def row(self, name: str) -> dict[str, Any]:
        (row,) = [r for r in self.report["rows"] if r["cell"] == name]
        return row

    def recording(self, record: Any) -> Path:
        """The MCAP file of one record's episode. A session plays a block of consecutive seeds,
        episode i with its first seed + i, and names episode i's file ``<session>-<i:04d>``."""
        first = min(r.seed for r in self.records if r.session_id == record.session_id)
        name = f"{record.session_id}-{record.seed - first:04d}.mcap"
        paths = sorted(self.data_dir.rglob(name))
        assert paths, f"no recording {name} under {self.data_dir}"
        return paths[0]


@pytest.fixture(scope="session")
def table_i_run(assisted_server: ServerProcess,
                tmp_path_factory: pytest.TempPathFactory) -> TableIRun:
    from server.evaluation.cells import CELLS
    from server.evaluation.harness import ModesEvalConfig, run_modes_eval
    from server.evaluation.report import modes_report

    config = ModesEvalConfig(
        tasks=("pick_place",), cells=tuple(CELLS[name] for name in TABLE_I_CELLS),
        episodes=TABLE_I_EPISODES, first_seed=TABLE_I_FIRST_SEED, concurrency=2,
        block=TABLE_I_EPISODES,
        results_path=tmp_path_factory.mktemp("table-i") / "modes.jsonl",
        server=assisted_server.base_url, api_key=assisted_server.api_key,
    )
    run = run_modes_eval(config, progress=print)  # per-episode lines, shown if a test fails
    return TableIRun(records=list(run.records), report=modes_report(config, run),
                     run_errors=list(run.run_errors), seconds=run.seconds,
                     data_dir=assisted_server.data_dir)
