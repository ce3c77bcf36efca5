"""``tandem view EPISODE``: look at an episode in rerun.

``EPISODE`` is an episode id (its recording is fetched from the object store) or the path of a
``.mcap`` recording. With a display and the ``rerun`` viewer at hand the episode opens in it;
otherwise (a headless server) an ``.rrd`` file is written to open elsewhere with ``rerun``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

from server.commands.export import add_store_arguments, local_recording
from storage.errors import StorageError


def register(subparsers: Any) -> None:
    """Add ``view``."""
    parser = subparsers.add_parser("view", help="open an episode in the rerun viewer")
    parser.add_argument("episode", help="episode id, or the path of a .mcap recording")
    parser.add_argument("--out", type=Path, help="write this .rrd instead of opening a viewer")
    parser.add_argument("--no-viewer", action="store_true",
                        help="never start a viewer; write <episode>.rrd in the current directory")
    add_store_arguments(parser)
    parser.set_defaults(func=_view)


def viewer_available() -> bool:
    """Whether a rerun viewer could open a window here."""
    has_display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
                       or sys.platform in ("darwin", "win32"))
    rerun = Path(sys.executable).parent / "rerun"
    return has_display and (rerun.exists() or shutil.which("rerun") is not None)


def _view(args: argparse.Namespace) -> int:
    from storage.export.rerun_export import export_rerun, spawn_viewer

    try:
        with tempfile.TemporaryDirectory(prefix="tandem-view-") as tmp:
            recording = local_recording(args, Path(tmp))
            if args.out is None and not args.no_viewer and viewer_available():
                spawn_viewer(recording)
                print(f"opened {args.episode} in the rerun viewer")
                return 0
            out = args.out or Path.cwd() / f"{Path(args.episode).stem}.rrd"
            export_rerun(recording, out)
    except (StorageError, ValueError) as exc:
        print(f"tandem view: {exc}", file=sys.stderr)
        return 1
    print(f"{out}: no viewer here; open it with `rerun {out}`")
    return 0
