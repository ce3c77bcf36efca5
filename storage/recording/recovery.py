"""Turning recordings cut short by a crash into valid, readable MCAP files.

A recorder that dies (``kill -9``, OOM, power loss) leaves ``<name>.mcap.partial``: the MCAP
header, the episode metadata and every chunk flushed so far, possibly followed by a torn
record. :func:`recover_interrupted` keeps every complete record whose CRC checks, drops the torn
tail, and rewrites the rest into ``<name>.mcap`` with a summary, the ``interrupted`` outcome
and a ``tandem.recovery`` record saying what was lost. The server calls it on start and marks
the reported episodes ``interrupted``: a recording is never silently lost, nor left unreadable.
"""

from __future__ import annotations

import io
import mmap
import os
import struct
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    Footer,
    Header,
    McapRecord,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, Writer

from protocol.vocabulary import EpisodeOutcome
from storage.recording.durable import (
    PARTIAL_SUFFIX,
    RECOVERING_SUFFIX,
    final_path_of_partial,
    fsync_directory,
    publish,
)
from storage.recording.errors import RecordingFormatError
from storage.recording.reader import meta_from_record, read_recording_info
from storage.recording.schemas import LIBRARY, META_RECORD, OUTCOME_RECORD, PROFILE, TOPIC_STEP
from storage.recording.step import EpisodeMeta

_MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])
_RECORD_HEADER = struct.Struct("<BQ")
RECOVERY_RECORD = "tandem.recovery"


@dataclass(frozen=True)
class RecoveredRecording:
    """One recording found unfinished, and what recovery made of it."""

    path: Path  # the valid .mcap file now in place
    episode_id: str | None  # None: the crash came before the metadata was durable
    meta: EpisodeMeta | None
    outcome: str  # interrupted, or the file's own outcome if only the final rename was missing
    steps_recovered: int
    last_step: int | None
    bytes_discarded: int  # torn tail that could not be kept


@dataclass
class _Salvage:
    header: Header | None
    records: list[McapRecord]  # schemas, channels, messages, metadata, attachments in order
    good_bytes: int
    complete: bool  # a footer was reached: the file was finished, only the rename is missing


def _records_in(body: memoryview, opcode: int) -> Iterator[McapRecord]:
    stream = ReadDataStream(io.BytesIO(body))
    length = len(body)
    if opcode == Opcode.CHUNK:
        chunk = Chunk.read(stream)
        # The CRC catches a chunk whose bytes are complete but wrong (bad sector, torn page).
        yield from breakup_chunk(chunk, validate_crc=True)
    elif opcode == Opcode.SCHEMA:
        yield Schema.read(stream)
    elif opcode == Opcode.CHANNEL:
        yield Channel.read(stream)
    elif opcode == Opcode.MESSAGE:
        yield Message.read(stream, length)
    elif opcode == Opcode.METADATA:
        yield Metadata.read(stream)
    elif opcode == Opcode.ATTACHMENT:
        yield Attachment.read(stream)
    elif opcode == Opcode.HEADER:
        yield Header.read(stream)
    elif opcode == Opcode.FOOTER:
        yield Footer.read(stream)
    # Indexes, statistics, data-end and summary records are rebuilt by the new writer.


def _salvage(data: memoryview) -> _Salvage:
    """Every complete, CRC-valid record at the start of ``data``; stops at the first bad one."""
    salvage = _Salvage(header=None, records=[], good_bytes=0, complete=False)
    if bytes(data[:8]) != _MAGIC:
        return salvage
    offset = len(_MAGIC)
    salvage.good_bytes = offset
    while offset + _RECORD_HEADER.size <= len(data):
        opcode, length = _RECORD_HEADER.unpack_from(data, offset)
        end = offset + _RECORD_HEADER.size + length
        if end > len(data):
            break  # torn tail: the record's bytes never all reached the disk
        try:
            records = list(_records_in(data[offset + _RECORD_HEADER.size:end], opcode))
        except Exception:  # noqa: BLE001 - any decode failure (McapError, CRC, zstd, struct,
            break  # utf-8...) means the bytes from here on are garbage
        offset = end
        salvage.good_bytes = offset
        for record in records:
            if isinstance(record, Header):
                salvage.header = record
            elif isinstance(record, Footer):
                salvage.complete = True
            else:
                salvage.records.append(record)
        if salvage.complete:
            break
    return salvage


def _rewrite(salvage: _Salvage, target: Path, discarded: int, source: Path) -> tuple[
        EpisodeMeta | None, int, int | None]:
    """Write the salvaged records to ``target`` as a complete MCAP file; fsync it."""
    meta: EpisodeMeta | None = None
    steps = 0
    last_step: int | None = None
    with open(target, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile=PROFILE, library=LIBRARY)
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        step_channels: set[int] = set()
        have_outcome = False
        for record in salvage.records:
            if isinstance(record, Schema):
                schema_ids[record.id] = writer.register_schema(record.name, record.encoding,
                                                               record.data)
            elif isinstance(record, Channel):
                channel_ids[record.id] = writer.register_channel(
                    record.topic, record.message_encoding, schema_ids.get(record.schema_id, 0),
                    dict(record.metadata))
                if record.topic == TOPIC_STEP:
                    step_channels.add(record.id)
            elif isinstance(record, Message):
                if record.channel_id not in channel_ids:
                    continue  # its channel was lost with the torn tail: unreadable anyway
                writer.add_message(channel_ids[record.channel_id], record.log_time, record.data,
                                   record.publish_time, record.sequence)
                if record.channel_id in step_channels:
                    steps += 1
                    last_step = record.sequence
            elif isinstance(record, Metadata):
                if record.name == META_RECORD:
                    try:
                        meta = meta_from_record(dict(record.metadata), source)
                    except RecordingFormatError:
                        meta = None
                have_outcome = have_outcome or record.name == OUTCOME_RECORD
                writer.add_metadata(record.name, dict(record.metadata))
            elif isinstance(record, Attachment):
                writer.add_attachment(record.create_time, record.log_time, record.name,
                                      record.media_type, record.data)
        if not have_outcome:
            writer.add_metadata(OUTCOME_RECORD, {
                "outcome": EpisodeOutcome.INTERRUPTED.value,
                "failure_reason": "recorder process died before close",
                "steps_written": str(steps),
            })
        writer.add_metadata(RECOVERY_RECORD, {
            "recovered_from": source.name,
            "recovered_at_ns": str(time.time_ns()),
            "steps_recovered": str(steps),
            "last_step": "" if last_step is None else str(last_step),
            "bytes_kept": str(salvage.good_bytes),
            "bytes_discarded": str(discarded),
            "was_complete": str(salvage.complete).lower(),
        })
        writer.finish()
        stream.flush()
        os.fsync(stream.fileno())
    return meta, steps, last_step


def recover_file(partial: str | os.PathLike[str]) -> RecoveredRecording:
    """Recover one ``.mcap.partial`` file into its ``.mcap`` and delete the partial."""
    partial = Path(partial)
    final = final_path_of_partial(partial)
    size = partial.stat().st_size
    with open(partial, "rb") as stream:
        if size == 0:
            salvage = _Salvage(header=None, records=[], good_bytes=0, complete=False)
        else:
            with mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ) as mapped:
                salvage = _salvage(memoryview(mapped))
    if final.exists():
        # A previous recovery (or close) published the file but died before deleting the
        # partial: the published file wins, the partial is a stale copy.
        info = read_recording_info(final)
        os.unlink(partial)
        fsync_directory(partial.parent)
        return RecoveredRecording(path=final, episode_id=info.meta.episode_id, meta=info.meta,
                                  outcome=info.outcome or EpisodeOutcome.INTERRUPTED,
                                  steps_recovered=info.step_count, last_step=None,
                                  bytes_discarded=0)
    temporary = final.with_name(final.name + RECOVERING_SUFFIX)
    meta, steps, last_step = _rewrite(salvage, temporary, size - salvage.good_bytes, partial)
    publish(temporary, final)
    os.unlink(partial)
    fsync_directory(partial.parent)
    outcome: str = EpisodeOutcome.INTERRUPTED
    if salvage.complete:
        outcome = read_recording_info(final).outcome or EpisodeOutcome.INTERRUPTED
    return RecoveredRecording(
        path=final, episode_id=meta.episode_id if meta else None, meta=meta, outcome=outcome,
        steps_recovered=steps, last_step=last_step, bytes_discarded=size - salvage.good_bytes)


def recover_interrupted(directory: str | os.PathLike[str]) -> list[RecoveredRecording]:
    """Recover every unfinished recording under ``directory`` (recursively), oldest first.

    Call it before any recorder starts in that directory (on server start): a ``.partial``
    that a live recorder is writing would be taken for a crashed one.
    """
    directory = Path(directory)
    if not directory.is_dir():
        return []
    for leftover in directory.rglob("*" + RECOVERING_SUFFIX):
        leftover.unlink()  # a recovery that died half-way; its partial is still there
    partials = sorted(directory.rglob("*.mcap" + PARTIAL_SUFFIX), key=lambda p: p.stat().st_mtime)
    return [recover_file(partial) for partial in partials]


__all__ = ["RecoveredRecording", "recover_file", "recover_interrupted"]
