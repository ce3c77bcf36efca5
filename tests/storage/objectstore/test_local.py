from pathlib import Path

import pytest

from storage.errors import ObjectStoreError
from storage.objectstore import LocalObjectStore
from storage.objectstore.local import INCOMING_DIR


def test_objects_are_plain_files_under_the_root(tmp_path: Path) -> None:
    store = LocalObjectStore(tmp_path / "objects")
    store.put_bytes("recordings/s/e.mcap", b"data")
    assert (tmp_path / "objects" / "recordings" / "s" / "e.mcap").read_bytes() == b"data"
    assert store.path("recordings/s/e.mcap") == tmp_path / "objects" / "recordings" / "s" / "e.mcap"
    assert store.url("recordings/s/e.mcap").startswith("file:///")


def test_writes_leave_no_temporary_files(tmp_path: Path) -> None:
    store = LocalObjectStore(tmp_path)
    source = tmp_path / "src.bin"
    source.write_bytes(b"x" * 1000)
    store.put_file("a/b", source)
    store.put_bytes("a/b", b"y")
    assert list((tmp_path / INCOMING_DIR).iterdir()) == []
    assert [info.key for info in store.list()] == ["a/b", "src.bin"]  # .incoming never listed


def test_a_failed_write_keeps_the_previous_object(tmp_path: Path) -> None:
    store = LocalObjectStore(tmp_path)
    store.put_bytes("k", b"committed")

    class Exploding:
        def read(self, size: int = -1) -> bytes:
            raise OSError("disk on fire")

    # A reader that fails midway stands in for a crash during the copy.
    with pytest.raises(ObjectStoreError, match="disk on fire"):
        store._write("k", lambda sink: sink.write(Exploding().read()))
    assert store.get("k") == b"committed"
    assert list((tmp_path / INCOMING_DIR).iterdir()) == []


def test_delete_prunes_empty_directories_but_not_the_root(tmp_path: Path) -> None:
    store = LocalObjectStore(tmp_path / "root")
    store.put_bytes("a/b/c/d", b"1")
    store.delete("a/b/c/d")
    assert not (tmp_path / "root" / "a").exists()
    assert (tmp_path / "root").is_dir()


def test_an_object_cannot_also_be_a_prefix_locally(tmp_path: Path) -> None:
    store = LocalObjectStore(tmp_path)
    store.put_bytes("a/b", b"1")
    with pytest.raises(ObjectStoreError, match="prefix of other objects"):
        store.put_bytes("a", b"2")
    assert store.get("a/b") == b"1"


def test_an_unwritable_root_is_an_object_store_error(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_bytes(b"")
    with pytest.raises(ObjectStoreError, match="cannot create"):
        LocalObjectStore(blocker / "objects")
