import pytest

from storage.errors import ObjectStoreError
from storage.objectstore import S3ObjectStore
from tests.storage.objectstore.conftest import REGION, s3_store


def test_prefixes_isolate_stores_sharing_a_bucket(s3_endpoint: str) -> None:
    first = s3_store(s3_endpoint, prefix="lab-a")
    second = S3ObjectStore(first.bucket, "lab-b/", endpoint_url=s3_endpoint, region_name=REGION)
    first.put_bytes("k", b"a")
    second.put_bytes("k", b"b")
    assert (first.get("k"), second.get("k")) == (b"a", b"b")
    assert [info.key for info in first.list()] == ["k"]
    raw = first.client.list_objects_v2(Bucket=first.bucket)["Contents"]
    assert sorted(item["Key"] for item in raw) == ["lab-a/k", "lab-b/k"]


def test_a_missing_bucket_is_an_object_store_error(s3_endpoint: str) -> None:
    store = S3ObjectStore("no-such-bucket-here", endpoint_url=s3_endpoint, region_name=REGION)
    with pytest.raises(ObjectStoreError):
        store.put_bytes("k", b"x")


def test_an_unreachable_endpoint_is_an_object_store_error() -> None:
    store = S3ObjectStore(
        "b",
        endpoint_url="http://127.0.0.1:1",
        region_name=REGION,
        aws_access_key_id="x",
        aws_secret_access_key="y",
    )
    with pytest.raises(ObjectStoreError, match="failed"):
        store.get("k")


def test_presign_expiry_is_bounded(s3_endpoint: str) -> None:
    store = s3_store(s3_endpoint)
    store.put_bytes("k", b"x")
    with pytest.raises(ObjectStoreError, match="expires_s"):
        store.url("k", expires_s=0)


def test_bad_bucket_names_are_refused() -> None:
    with pytest.raises(ObjectStoreError, match="bucket"):
        S3ObjectStore("a/b")
