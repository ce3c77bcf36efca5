"""Frames over real OS pipes: partial reads, coalescing under congestion, nothing lost."""

from __future__ import annotations

import asyncio
import os
import threading

import pytest

from server.worker.ipc import (
    AsyncPipeReader,
    AsyncPipeWriter,
    FrameDecoder,
    IpcError,
    ThreadedPipeWriter,
    encode_frame,
    read_frames_forever,
)


def test_decoder_reassembles_frames_split_anywhere() -> None:
    messages = [{"n": i, "pad": "x" * (i * 37)} for i in range(20)]
    stream = b"".join(encode_frame(m) for m in messages)
    decoder, out = FrameDecoder(), []
    for start in range(0, len(stream), 7):
        out += decoder.feed(stream[start:start + 7])
    assert out == messages


def test_decoder_refuses_a_corrupt_length() -> None:
    with pytest.raises(IpcError, match="corrupt"):
        FrameDecoder().feed(b"\xff\xff\xff\xff")


def test_async_writer_coalesces_samples_but_keeps_every_other_message() -> None:
    async def scenario() -> list:
        read_fd, write_fd = os.pipe()
        writer = AsyncPipeWriter(write_fd, asyncio.get_running_loop())
        big = "y" * 300_000  # fills the pipe: the writer is congested from here on
        writer.send({"kind": "big", "pad": big})
        for i in range(50):
            writer.send({"kind": "sample", "i": i}, coalesce="sample")
            writer.send({"kind": "intent", "i": i})
        received: list = []
        done = asyncio.Event()

        def on_message(message: dict) -> None:
            received.append(message)
            if message["kind"] == "sample" and message["i"] == 49:
                done.set()

        reader = AsyncPipeReader(read_fd, on_message, done.set, asyncio.get_running_loop())
        await asyncio.wait_for(done.wait(), 10)
        reader.close()
        writer.close()
        os.close(read_fd)
        os.close(write_fd)
        assert writer.coalesced == 49
        return received

    received = asyncio.run(scenario())
    kinds = [m["kind"] for m in received]
    assert kinds[0] == "big"
    assert [m["i"] for m in received if m["kind"] == "intent"] == list(range(50))
    assert [m["i"] for m in received if m["kind"] == "sample"] == [49]  # latest wins


def test_threaded_writer_and_blocking_reader_round_trip_until_eof() -> None:
    read_fd, write_fd = os.pipe()
    received: list = []
    reader = threading.Thread(target=read_frames_forever, args=(read_fd, received.append))
    reader.start()
    writer = ThreadedPipeWriter(write_fd)
    for i in range(100):
        writer.send({"event": i})
        writer.send({"state": i}, coalesce="state")
    writer.close()
    os.close(write_fd)
    reader.join(10)
    os.close(read_fd)
    events = [m["event"] for m in received if "event" in m]
    states = [m["state"] for m in received if "state" in m]
    assert events == list(range(100))
    assert states and states[-1] == 99 and states == sorted(states)
