"""``tandem export lerobot|maniskill|rerun``: datasets for the tools labs already train with.

Episodes are chosen with the same filters as ``GET /episodes`` (``--task``, ``--status``,
``--control-source human:correction``, ``--started-after``...; see ``EpisodeFilter``). Without
``--limit``/``--offset`` every matching episode is exported. The database and object store
default to the server's (``TANDEM_DATABASE_URL``, ``TANDEM_OBJECT_STORE_URL``,
``TANDEM_DATA_DIR``).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

from storage.db import Database, EpisodeFilter, resolve_database_url
from storage.errors import StorageError
from storage.objectstore import ObjectStore, open_object_store

if TYPE_CHECKING:  # imported lazily at run time, like the exporters (keeps `--help` cheap)
    from storage.export.selection import Selection

#: Every EpisodeFilter field becomes a `--flag` (values parsed as the REST query parses them).
_FILTER_FIELDS = [f.name for f in dataclasses.fields(EpisodeFilter)]


def add_store_arguments(parser: argparse.ArgumentParser) -> None:
    """``--url``, ``--data-dir``, ``--object-store``: where the index and recordings are."""
    parser.add_argument("--url", help="database URL (default: the server's database)")
    parser.add_argument("--data-dir", type=Path, help="data directory (default: TANDEM_DATA_DIR)")
    parser.add_argument("--object-store", help="object store path or s3:// URL "
                                               "(default: the server's)")


def open_stores(args: argparse.Namespace) -> tuple[Database, ObjectStore]:
    """The database and object store the arguments (or the server's settings) name."""
    if args.url or args.data_dir is not None:
        url = resolve_database_url(args.url, args.data_dir)
        store_location: str | Path | None = args.object_store or args.data_dir
    else:
        # Imported here so that `tandem --help` does not need the server's settings to validate.
        from server.settings import TandemSettings

        settings = TandemSettings()
        url = resolve_database_url(settings.database_url, settings.data_dir)
        store_location = args.object_store or settings.object_store_url
    if store_location is None:
        raise StorageError("no object store: pass --object-store or --data-dir")
    return Database.open(url), open_object_store(store_location)


def _add_filter_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("episode filters (as in GET /episodes)")
    for name in _FILTER_FIELDS:
        group.add_argument(f"--{name.replace('_', '-')}", dest=f"filter_{name}", metavar="VALUE")


def episode_filter(args: argparse.Namespace) -> EpisodeFilter:
    """The ``EpisodeFilter`` of the ``--<filter>`` flags; all episodes unless paged."""
    given = {name: value for name in _FILTER_FIELDS
             if (value := getattr(args, f"filter_{name}", None)) is not None}
    criteria = EpisodeFilter.from_mapping(given)
    if "limit" not in given and "offset" not in given:
        criteria = criteria.without_page()
    return criteria


def register(subparsers: Any) -> None:
    """Add ``export lerobot``, ``export maniskill`` and ``export rerun``."""
    parser = subparsers.add_parser("export", help="export episodes: LeRobot, ManiSkill, rerun")
    kinds = parser.add_subparsers(dest="export_kind", metavar="FORMAT", required=True)

    lerobot = kinds.add_parser("lerobot", help="a LeRobotDataset v3.0 directory")
    lerobot.add_argument("output", type=Path, help="dataset root (must not exist or be empty)")
    lerobot.add_argument("--repo-id", default="tandem/episodes", help="owner/name of the dataset")
    lerobot.add_argument("--no-points", action="store_true", help="leave out point clouds")
    lerobot.set_defaults(func=_export_lerobot)

    maniskill = kinds.add_parser("maniskill", help="a ManiSkill trajectory file (.h5 + .json)")
    maniskill.add_argument("output", type=Path, help="trajectory file, ending in .h5")
    maniskill.set_defaults(func=_export_maniskill)

    for sub in (lerobot, maniskill):
        add_store_arguments(sub)
        _add_filter_arguments(sub)

    rerun = kinds.add_parser("rerun", help="one episode as a rerun recording (.rrd)")
    rerun.add_argument("episode", help="episode id, or the path of a .mcap recording")
    rerun.add_argument("output", type=Path, help="the .rrd file to write")
    add_store_arguments(rerun)
    rerun.set_defaults(func=_export_rerun)


def _select(args: argparse.Namespace, workdir: Path) -> Selection | None:
    from storage.export.selection import select_recordings

    database, store = open_stores(args)
    try:
        selection = select_recordings(database, store, episode_filter(args), workdir)
    finally:
        database.close()
    if selection.without_recording:
        print(f"tandem export: {len(selection.without_recording)} matching episode(s) have no "
              f"recording and are left out", file=sys.stderr)
    if not selection.episodes:
        print("tandem export: no episode with a recording matches", file=sys.stderr)
        return None
    return selection


def _run(what: str, action: Any) -> int:
    try:
        return int(action())
    except (StorageError, ValueError) as exc:
        print(f"tandem export {what}: {exc}", file=sys.stderr)
        return 1


def _export_lerobot(args: argparse.Namespace) -> int:
    def run() -> int:
        from storage.export.lerobot import export_lerobot

        with tempfile.TemporaryDirectory(prefix="tandem-export-") as tmp:
            selection = _select(args, Path(tmp))
            if selection is None:
                return 1
            # The index's ids, not the recordings' own (<session>-<index>): what the REST API
            # knows an episode by, so a frame joins back to GET /episodes/{id}.
            result = export_lerobot(selection.paths, args.output, repo_id=args.repo_id,
                                    include_points=not args.no_points,
                                    episode_ids=[e.episode_id for e in selection.episodes])
        print(f"{result.root}: LeRobot v3.0 dataset, {result.episodes} episodes, "
              f"{result.frames} frames at {result.fps} fps")
        return 0

    return _run("lerobot", run)


def _export_maniskill(args: argparse.Namespace) -> int:
    def run() -> int:
        from storage.export.maniskill import export_maniskill

        with tempfile.TemporaryDirectory(prefix="tandem-export-") as tmp:
            selection = _select(args, Path(tmp))
            if selection is None:
                return 1
            result = export_maniskill(selection.paths, args.output,
                                      episode_ids=[e.episode_id for e in selection.episodes])
        print(f"{result.h5_path} (+ {result.json_path.name}): {result.episodes} trajectories, "
              f"{result.with_env_states} with env states")
        return 0

    return _run("maniskill", run)


def local_recording(args: argparse.Namespace, workdir: Path) -> Path:
    """``args.episode`` as a local ``.mcap`` path: the file itself, or fetched by episode id."""
    candidate = Path(args.episode)
    if candidate.suffix == ".mcap" and candidate.is_file():
        return candidate
    from storage.export.selection import fetch_recording

    database, store = open_stores(args)
    try:
        return fetch_recording(database, store, args.episode, workdir).path
    finally:
        database.close()


def _export_rerun(args: argparse.Namespace) -> int:
    def run() -> int:
        from storage.export.rerun_export import export_rerun

        with tempfile.TemporaryDirectory(prefix="tandem-export-") as tmp:
            path = export_rerun(local_recording(args, Path(tmp)), args.output)
        print(f"{path}: rerun recording (open it with `rerun {path}`)")
        return 0

    return _run("rerun", run)
