"""Generate a simulator-safe copy of a shipped URDF.

SAPIEN 3.0.3 turns URDF `<mimic>` joints into stiff tendon constraints; with the Ability hand's
tiny finger masses they blow up once the hand is driven, and the simulation silently goes NaN
within a few steps. Our copy drops the `<mimic>` tags (the controller enforces the coupling
instead, see `sim.robots.controllers`) and rewrites mesh paths to absolute ones so the copy can
live in a writable cache directory while the meshes stay in the (maybe read-only) wheel.
"""

from __future__ import annotations

import hashlib
import os
import xml.etree.ElementTree as ET
from pathlib import Path

from sim.assets import cache_dir
from sim.errors import SimError

# Bump when the transformation changes, so stale cached copies are regenerated.
_TRANSFORM_VERSION = "1"


def strip_mimic(source: Path) -> str:
    """The URDF text of `source` without `<mimic>` tags and with absolute mesh filenames."""
    try:
        tree = ET.parse(source)
    except (OSError, ET.ParseError) as err:
        raise SimError(f"cannot read URDF {source}: {err}") from err
    root = tree.getroot()
    for joint in root.iter("joint"):
        for mimic in joint.findall("mimic"):
            joint.remove(mimic)
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename")
        if filename and not filename.startswith(("package://", "/")):
            mesh.set("filename", os.path.normpath(source.parent / filename))
    return ET.tostring(root, encoding="unicode")


def mimic_free_copy(source: Path) -> Path:
    """Path of a cached mimic-free copy of `source`, written atomically if missing."""
    digest = hashlib.sha256(source.read_bytes() + _TRANSFORM_VERSION.encode()).hexdigest()[:16]
    target = cache_dir("urdf") / f"{source.stem}.nomimic.{digest}.urdf"
    if not target.exists():
        # Several session workers may start at once: write to a private file, then rename.
        tmp = target.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(strip_mimic(source))
        os.replace(tmp, target)
    return target


def joint_efforts(urdf_path: Path, names: list[str]) -> list[float]:
    """The `<limit effort>` of each joint in `names` (N·m or N), read from `urdf_path`."""
    root = ET.parse(urdf_path).getroot()
    efforts: dict[str, float] = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        if limit is not None and limit.get("effort") is not None:
            efforts[joint.get("name", "")] = float(limit.get("effort", "0"))
    missing = [n for n in names if n not in efforts]
    if missing:
        raise SimError(f"{urdf_path} gives no effort limit for joints {missing}")
    return [efforts[n] for n in names]
