from pathlib import Path

import pytest

from storage.errors import ObjectStoreError
from storage.objectstore import LocalObjectStore, S3ObjectStore, open_object_store
from tests.storage.objectstore.conftest import REGION


def test_paths_and_file_urls_open_local_stores(tmp_path: Path) -> None:
    for location in (tmp_path / "a", str(tmp_path / "b"), (tmp_path / "c d").as_uri()):
        store = open_object_store(location)
        assert isinstance(store, LocalObjectStore)
    assert open_object_store((tmp_path / "c d").as_uri()).root == tmp_path / "c d"  # type: ignore[attr-defined]


def test_s3_urls_open_s3_stores_with_their_options(s3_endpoint: str) -> None:
    store = open_object_store(
        f"s3://tandem-factory/runs/2025?endpoint_url={s3_endpoint}&region={REGION}&create_bucket=true"
    )
    assert isinstance(store, S3ObjectStore)
    assert (store.bucket, store.prefix, store.endpoint_url) == (
        "tandem-factory",
        "runs/2025/",
        s3_endpoint,
    )
    store.put_bytes("x", b"1")
    assert store.get("x") == b"1"


@pytest.mark.parametrize(
    ("location", "message"),
    [
        ("ftp://host/dir", "unsupported object store"),
        ("", "path or URL"),
        ("file://remote-host/dir", "remote host"),
        ("s3://bucket?colour=blue", "unknown s3 URL parameter"),
    ],
)
def test_unusable_locations_are_refused(location: str, message: str) -> None:
    with pytest.raises(ObjectStoreError, match=message):
        open_object_store(location)
