"""Each bridge builds as a wheel of its own that carries the protocol and session client it
needs, and nothing of the server, simulator or storage."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
BRIDGES = {
    "tandem_controller_bridge": ("clients/controller_bridge",
                                 {"protocol", "clients/session", "clients/controller_bridge"}),
    "tandem_vr_bridge": ("clients/vr_bridge", {"clients/vr_bridge"}),
}
FORBIDDEN = ("sim/", "server/", "storage/", "policies/", "migrations/", "clients/sim_operator/")


@pytest.fixture(scope="module")
def wheels(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("wheels")
    folders = [str(REPO / folder) for folder, _ in BRIDGES.values()]
    try:
        subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                        "--no-build-isolation", "-w", str(out), *folders],
                       check=True, capture_output=True, timeout=300)
    finally:
        for folder in folders:  # setuptools builds in the source folder (git-ignored)
            shutil.rmtree(Path(folder) / "build", ignore_errors=True)
    return {path.name.split("-")[0]: path for path in out.glob("*.whl")}


@pytest.mark.parametrize("name", sorted(BRIDGES))
def test_wheel_holds_its_packages_and_nothing_else(wheels: dict[str, Path], name: str) -> None:
    _, expected = BRIDGES[name]
    names = zipfile.ZipFile(wheels[name]).namelist()
    sources = [n for n in names if n.endswith(".py")]
    for package in expected:
        assert any(n.startswith(package + "/") for n in sources), package
    assert not [n for n in sources if n.startswith(FORBIDDEN)]
    entry_points = next(n for n in names if n.endswith("entry_points.txt"))
    script = name.replace("_", "-")
    assert script in zipfile.ZipFile(wheels[name]).read(entry_points).decode()
