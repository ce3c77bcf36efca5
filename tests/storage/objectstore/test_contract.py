"""The ObjectStore contract, checked identically on every implementation."""

from __future__ import annotations

import os
import urllib.request
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest

from storage.errors import InvalidObjectKeyError, ObjectNotFoundError, ObjectStoreError
from storage.objectstore import ObjectStore


def test_put_bytes_then_get_stat_exists(store: ObjectStore) -> None:
    before = datetime.now(UTC) - timedelta(seconds=5)
    info = store.put_bytes("recordings/s1/e1.mcap", b"\x89MCAP0\r\n")
    assert (info.key, info.size) == ("recordings/s1/e1.mcap", 8)
    assert info.modified.tzinfo is not None and info.modified >= before
    assert store.get("recordings/s1/e1.mcap") == b"\x89MCAP0\r\n"
    assert store.stat("recordings/s1/e1.mcap").size == 8
    assert store.exists("recordings/s1/e1.mcap")
    assert not store.exists("recordings/s1/e2.mcap")
    assert not store.exists("recordings/s1")  # a prefix is not an object


def test_put_replaces_an_existing_object(store: ObjectStore) -> None:
    store.put_bytes("k", b"old")
    store.put_bytes("k", b"new and longer")
    assert store.get("k") == b"new and longer"


def test_put_file_streams_a_large_file_and_get_file_copies_it_back(
    store: ObjectStore, tmp_path: Path
) -> None:
    payload = os.urandom(9 * 1024 * 1024 + 17)  # > boto3's 8 MiB multipart threshold
    source = tmp_path / "big.bin"
    source.write_bytes(payload)
    info = store.put_file("ckpt/policy.pt", source)
    assert info.size == len(payload)
    with store.open("ckpt/policy.pt") as stream:
        assert stream.read(4) == payload[:4]
        assert stream.read() == payload[4:]
    copy = store.get_file("ckpt/policy.pt", tmp_path / "copy" / "policy.pt")
    assert copy.read_bytes() == payload


def test_missing_objects_raise_not_found(store: ObjectStore, tmp_path: Path) -> None:
    for operation in (store.get, store.open, store.stat):
        with pytest.raises(ObjectNotFoundError):
            operation("nope/missing.bin")
    with pytest.raises(ObjectStoreError):
        store.put_file("k", tmp_path / "does-not-exist")


def test_list_is_a_sorted_string_prefix_listing(store: ObjectStore) -> None:
    for key in ["b/2", "a/1", "a/10", "a-1", "a/0/deep", "c"]:
        store.put_bytes(key, key.encode())
    assert [info.key for info in store.list()] == ["a-1", "a/0/deep", "a/1", "a/10", "b/2", "c"]
    assert [info.key for info in store.list("a/")] == ["a/0/deep", "a/1", "a/10"]
    assert [info.key for info in store.list("a/1")] == ["a/1", "a/10"]
    assert [info.key for info in store.list("a")] == ["a-1", "a/0/deep", "a/1", "a/10"]
    assert list(store.list("zzz/")) == []
    assert {info.key: info.size for info in store.list("b")} == {"b/2": 3}


def test_delete_is_idempotent(store: ObjectStore) -> None:
    store.put_bytes("x/y/z", b"1")
    store.put_bytes("x/keep", b"2")
    store.delete("x/y/z")
    store.delete("x/y/z")
    assert not store.exists("x/y/z")
    assert [info.key for info in store.list()] == ["x/keep"]


def test_url_serves_the_object(store: ObjectStore) -> None:
    store.put_bytes("exports/ep.rrd", b"rerun bytes")
    url = store.url("exports/ep.rrd", expires_s=60)
    with urllib.request.urlopen(url, timeout=10) as response:  # file:// or presigned http://
        assert response.read() == b"rerun bytes"


def test_bad_keys_are_refused_by_every_operation(store: ObjectStore, tmp_path: Path) -> None:
    (tmp_path / "f").write_bytes(b"x")
    operations = [
        lambda: store.put_bytes("../escape", b"x"),
        lambda: store.put_file("/abs", tmp_path / "f"),
        lambda: store.get("a//b"),
        lambda: store.open(".incoming/x"),
        lambda: store.exists("a/./b"),
        lambda: store.delete(""),
        lambda: store.url("trailing/"),
        lambda: list(store.list("/")),
    ]
    for operation in operations:
        with pytest.raises(InvalidObjectKeyError):
            operation()


def test_put_bytes_refuses_text(store: ObjectStore) -> None:
    with pytest.raises(ObjectStoreError, match="bytes"):
        store.put_bytes("k", "text")  # type: ignore[arg-type]
