"""`ServerProcess`: `tandem serve` in a child process with its own data directory."""

from __future__ import annotations

from pathlib import Path

import pytest

from server.launcher import ServerProcess


@pytest.mark.slow
def test_a_relative_data_directory_is_the_callers(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The child runs in the repository root; the data must still land under the caller's cwd.
    monkeypatch.chdir(tmp_path)
    server = ServerProcess(Path("runs") / "data")
    assert server.data_dir == tmp_path / "runs" / "data"
    with server.running():
        assert (tmp_path / "runs" / "data" / "tandem.db").stat().st_size > 0
    repo_root = Path(__file__).resolve().parents[2]
    assert "tandem.db" not in {p.name for p in repo_root.glob("runs/data/*")}
