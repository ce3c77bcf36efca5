"""Where ManiSkill and Tandem keep assets on disk.

ManiSkill reads `MS_ASSET_DIR` once, when `mani_skill` is first imported, and prompts on stdin to
download anything missing from it. Tandem uses only assets shipped inside the mani-skill wheel
plus meshes it generates itself, so we point `MS_ASSET_DIR` at a project-local directory before
anything imports mani_skill: nothing then lands in `~/.maniskill` and nothing prompts.
Every module of `sim` that imports mani_skill imports this module first.
"""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT: Path = Path(__file__).resolve().parent.parent

# An explicit environment variable wins, so deployments can put the cache on another disk.
TANDEM_DATA_DIR: Path = Path(os.environ.get("TANDEM_DATA_DIR", REPO_ROOT / ".tandem"))


def ensure_ms_asset_dir() -> Path:
    """Default `MS_ASSET_DIR` to `<repo>/.tandem/ms_assets` (unless set) and create it."""
    path = Path(os.environ.setdefault("MS_ASSET_DIR", str(TANDEM_DATA_DIR / "ms_assets")))
    path.mkdir(parents=True, exist_ok=True)
    return path


def cache_dir(*parts: str) -> Path:
    """A writable directory for generated assets (URDF copies, procedural meshes).

    The mani-skill package directory may be read-only, so generated files never go there.
    `TANDEM_CACHE_DIR` overrides the default `<data dir>/cache`.
    """
    root = Path(os.environ.get("TANDEM_CACHE_DIR", TANDEM_DATA_DIR / "cache"))
    path = root.joinpath(*parts)
    path.mkdir(parents=True, exist_ok=True)
    return path


def maniskill_package_dir() -> Path:
    """The installed mani_skill package directory, found without importing mani_skill."""
    import importlib.util

    spec = importlib.util.find_spec("mani_skill")
    if spec is None or spec.origin is None:
        from sim.errors import SimError

        raise SimError("mani_skill is not installed in this environment")
    return Path(spec.origin).resolve().parent


def maniskill_robot_asset(*parts: str) -> Path:
    """A file under mani_skill's shipped `assets/robots/` directory."""
    return maniskill_package_dir().joinpath("assets", "robots", *parts)


ensure_ms_asset_dir()
