"""Episode downloads: the MCAP recording as stored, and each export of the one episode.

``GET /episodes/{id}/recording`` streams the object store's file in chunks (never whole in
memory). ``GET /episodes/{id}/export/{format}`` writes the export of the episode into a
temporary directory off the event loop (`storage.export`: the same code as ``tandem export``)
and streams it: LeRobot (a dataset directory) and ManiSkill (``.h5`` and ``.json``) as a zip,
rerun as its ``.rrd``; the files are removed once sent. Whoever may read the episode may
download it (an operator key: its own operator's).
"""

from __future__ import annotations

import asyncio
import shutil
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, BinaryIO, Literal

from fastapi import APIRouter
from fastapi import Path as PathParam
from starlette.background import BackgroundTask
from starlette.responses import StreamingResponse

from server.api.deps import DatabaseDep, SettingsDep
from server.api.errors import error_responses
from server.api.params import EpisodeId
from server.api.routes.episodes import load_episode
from server.auth.dependencies import AnyRole
from server.errors import InvalidSessionState
from server.settings import TandemSettings
from storage.db import EpisodeRow, EpisodeStatus
from storage.errors import NotFoundError, StorageError
from storage.objectstore import open_object_store

router = APIRouter(prefix="/episodes", tags=["downloads"])
CHUNK = 1 << 20
ExportFormat = Literal["lerobot", "maniskill", "rerun"]
NO_FILE = (404, "No episode with this id (that this key may see), or its recording is not in "
                "the object store.")
RUNNING = (409, "The episode is still running (its recording is not closed), or it cannot be "
                "exported in this format (the reason is in `detail`).")


def _binary(*media_types: str) -> dict[int | str, dict[str, object]]:
    binary = {"schema": {"type": "string", "format": "binary"}}
    return {200: {"content": {media: binary for media in media_types},
                  "description": "The file, streamed."}}


def _chunks(stream: BinaryIO) -> Iterator[bytes]:
    with stream:
        while chunk := stream.read(CHUNK):
            yield chunk


def _closed_recording(database: DatabaseDep, episode_id: str, principal: object) -> EpisodeRow:
    with database.read() as tx:
        row = load_episode(tx, episode_id, principal)  # type: ignore[arg-type]
    if row.status == EpisodeStatus.RUNNING:
        raise InvalidSessionState(f"episode {row.id} is still running: its recording is not "
                                  "closed yet")
    if row.recording_key is None:
        raise NotFoundError(f"episode {row.id} has no recording")
    return row


@router.get("/{episode_id}/recording", response_model=None,
            responses={**_binary("application/octet-stream"),
                       **error_responses(NO_FILE, RUNNING, 422)})
async def download_recording(principal: AnyRole, episode_id: EpisodeId, database: DatabaseDep,
                             settings: SettingsDep) -> StreamingResponse:
    """The episode's MCAP recording (``application/octet-stream``), streamed."""

    def open_file() -> tuple[BinaryIO, str, int]:
        row = _closed_recording(database, episode_id, principal)
        assert row.recording_key is not None and settings.object_store_url is not None
        store = open_object_store(settings.object_store_url)
        try:
            size = store.stat(row.recording_key).size
            return store.open(row.recording_key), Path(row.recording_key).name, size
        except (StorageError, OSError):
            raise NotFoundError(f"the recording of episode {row.id} is not in the object "
                                "store") from None

    stream, name, size = await asyncio.to_thread(open_file)
    return StreamingResponse(_chunks(stream), media_type="application/octet-stream", headers={
        "Content-Disposition": f'attachment; filename="{name}"', "Content-Length": str(size)})


def _export(settings: TandemSettings, row: EpisodeRow, kind: str, workdir: Path) -> Path:
    """The export of the one episode, as one file under ``workdir``."""
    from storage.export.lerobot import export_lerobot
    from storage.export.maniskill import export_maniskill
    from storage.export.rerun_export import export_rerun

    assert row.recording_key is not None and settings.object_store_url is not None
    store = open_object_store(settings.object_store_url)
    try:
        recording = store.get_file(row.recording_key, workdir / Path(row.recording_key).name)
    except (StorageError, OSError):
        raise NotFoundError(f"the recording of episode {row.id} is not in the object store"
                            ) from None
    try:
        if kind == "rerun":
            return export_rerun(recording, workdir / f"{row.id}.rrd")
        out = workdir / "export"
        if kind == "lerobot":
            export_lerobot([recording], out, episode_ids=[str(row.id)], robot_type=row.robot)
        else:
            out.mkdir()
            export_maniskill([recording], out / f"{row.id}.h5", episode_ids=[str(row.id)])
    except StorageError as exc:  # ExportError: this episode cannot be written so
        raise InvalidSessionState(f"cannot export episode {row.id} as {kind}: {exc}") from None
    archive = workdir / f"{row.id}-{kind}.zip"
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as zipped:
        for path in sorted(out.rglob("*")):
            if path.is_file():
                zipped.write(path, path.relative_to(out))
    return archive


@router.get("/{episode_id}/export/{format}", response_model=None,
            responses={**_binary("application/zip", "application/octet-stream"),
                       **error_responses(NO_FILE, RUNNING, 422)})
async def download_export(
    principal: AnyRole, episode_id: EpisodeId,
    format: Annotated[ExportFormat, PathParam(description="lerobot | maniskill (a zip) or "
                                                          "rerun (an .rrd).")],
    database: DatabaseDep, settings: SettingsDep,
) -> StreamingResponse:
    """The episode exported as ``tandem export`` would, streamed (``application/zip``; rerun:
    ``application/octet-stream``)."""
    workdir = Path(tempfile.mkdtemp(prefix="tandem-export-"))

    def build() -> Path:
        row = _closed_recording(database, episode_id, principal)
        return _export(settings, row, format, workdir)

    try:
        path = await asyncio.to_thread(build)
    except BaseException:
        shutil.rmtree(workdir, ignore_errors=True)
        raise
    media = "application/octet-stream" if format == "rerun" else "application/zip"
    return StreamingResponse(
        _chunks(path.open("rb")), media_type=media,
        headers={"Content-Disposition": f'attachment; filename="{path.name}"',
                 "Content-Length": str(path.stat().st_size)},
        background=BackgroundTask(shutil.rmtree, workdir, ignore_errors=True))
