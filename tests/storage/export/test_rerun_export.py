"""The rerun export, checked with rerun's own CLI (``rerun rrd verify`` / ``rrd print``)."""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from storage.export.errors import ExportError
from storage.export.rerun_export import export_rerun

RERUN = Path(sys.executable).parent / "rerun"


def test_rrd_verifies_and_holds_the_episode(tmp_path: Path,
                                            make_recording: Callable[..., Path]) -> None:
    rrd = export_rerun(make_recording("a", 15), tmp_path / "view" / "a.rrd")
    verify = subprocess.run([RERUN, "rrd", "verify", rrd], capture_output=True, text=True,
                            timeout=120, check=False)
    assert verify.returncode == 0, verify.stderr
    printed = subprocess.run([RERUN, "rrd", "print", rrd], capture_output=True, text=True,
                             timeout=120, check=False).stdout
    rows: dict[str, int] = {}
    for n, path in re.findall(r"with (\d+) rows \([^)]*\) - (\S+)", printed):
        rows[path] = rows.get(path, 0) + int(n)  # an entity may span several chunks
    assert rows["/world/points"] == 15
    assert rows["/world/ee"] == 15 and rows["/world/objects/cube"] == 15
    assert rows["/joints/qpos/joint_0"] == 15
    assert rows["/provenance/intervention"] == 15
    # synthetic steps switch human -> policy:grasp at step 40 only, so one control line here
    assert rows["/provenance/control"] == 1
    assert rows["/events"] == 1


def test_rrd_path_must_end_in_rrd(tmp_path: Path, make_recording: Callable[..., Path]) -> None:
    with pytest.raises(ExportError, match=".rrd"):
        export_rerun(make_recording("a", 2), tmp_path / "a.mcap2")
