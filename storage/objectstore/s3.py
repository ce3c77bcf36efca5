"""``S3ObjectStore``: objects in a bucket of any S3-compatible service (AWS, MinIO, Ceph...).

boto3 is imported when a store is created, not when :mod:`storage.objectstore` is imported,
so processes that only use the local store never pay for it. Credentials come from boto3's
usual chain (``AWS_ACCESS_KEY_ID``..., ``~/.aws``, instance roles) unless passed explicitly.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Iterator
from datetime import UTC
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO, TypeVar

from storage.errors import ObjectNotFoundError, ObjectStoreError
from storage.objectstore.base import ObjectInfo, ObjectStore, validate_key, validate_prefix

if TYPE_CHECKING:  # the stubs (boto3-stubs[s3], a dev dependency) are read by mypy only
    from botocore.exceptions import ClientError
    from botocore.response import StreamingBody
    from mypy_boto3_s3 import S3Client

T = TypeVar("T")
_MISSING_CODES = frozenset({"404", "NoSuchKey", "NotFound"})
MAX_PRESIGN_S = 7 * 24 * 3600  # SigV4's limit


class S3ObjectStore(ObjectStore):
    """Objects under ``prefix`` in ``bucket``: key ``a/b.mcap`` is ``s3://bucket/prefix/a/b.mcap``.

    S3 writes are atomic per object. ``create_bucket`` makes the bucket if it is missing
    (convenient for a fresh MinIO; on AWS buckets are usually made by the operator).
    """

    def __init__(
        self,
        bucket: str,
        prefix: str = "",
        *,
        endpoint_url: str | None = None,
        region_name: str | None = None,
        aws_access_key_id: str | None = None,
        aws_secret_access_key: str | None = None,
        create_bucket: bool = False,
        client: S3Client | None = None,
    ) -> None:
        if not bucket or "/" in bucket:
            raise ObjectStoreError(f"not an S3 bucket name: {bucket!r}")
        self.bucket = bucket
        self.prefix = "" if not prefix.strip("/") else validate_key(prefix.strip("/")) + "/"
        self.endpoint_url = endpoint_url
        if client is None:
            import boto3
            from botocore.config import Config

            client = boto3.client(
                "s3",
                endpoint_url=endpoint_url,
                region_name=region_name,
                aws_access_key_id=aws_access_key_id,
                aws_secret_access_key=aws_secret_access_key,
                # Path-style addressing works with every S3-compatible server on any host name.
                config=Config(s3={"addressing_style": "path"}, retries={"max_attempts": 5}),
            )
        self.client = client
        if create_bucket:
            self._ensure_bucket()

    def __repr__(self) -> str:
        return f"S3ObjectStore(s3://{self.bucket}/{self.prefix}, endpoint={self.endpoint_url!r})"

    def _name(self, key: str) -> str:
        return self.prefix + validate_key(key)

    def put_bytes(self, key: str, data: bytes) -> ObjectInfo:
        if not isinstance(data, bytes | bytearray | memoryview):
            raise ObjectStoreError(f"put_bytes takes bytes, got {type(data).__name__}")
        name = self._name(key)
        self._call(
            key, lambda: self.client.put_object(Bucket=self.bucket, Key=name, Body=bytes(data))
        )
        return self.stat(key)

    def put_file(self, key: str, path: Path | str) -> ObjectInfo:
        source = Path(path)
        if not source.is_file():
            raise ObjectStoreError(f"put_file: no file at {source}")
        name = self._name(key)
        # upload_file switches to multipart uploads for large files (recordings can be GBs).
        self._call(key, lambda: self.client.upload_file(str(source), self.bucket, name))
        return self.stat(key)

    def get(self, key: str) -> bytes:
        with self.open(key) as handle:
            return handle.read()

    def open(self, key: str) -> BinaryIO:
        name = self._name(key)
        response = self._call(key, lambda: self.client.get_object(Bucket=self.bucket, Key=name))
        reader = io.BufferedReader(_StreamingReader(response["Body"]), buffer_size=1 << 20)
        return reader

    def stat(self, key: str) -> ObjectInfo:
        name = self._name(key)
        head = self._call(key, lambda: self.client.head_object(Bucket=self.bucket, Key=name))
        return ObjectInfo(
            key=key, size=int(head["ContentLength"]), modified=head["LastModified"].astimezone(UTC)
        )

    def exists(self, key: str) -> bool:
        try:
            self.stat(key)
        except ObjectNotFoundError:
            return False
        return True

    def list(self, prefix: str = "") -> Iterator[ObjectInfo]:
        validate_prefix(prefix)
        pages = self.client.get_paginator("list_objects_v2").paginate(
            Bucket=self.bucket, Prefix=self.prefix + prefix
        )
        iterator = iter(pages)
        while True:
            page = self._call(prefix, lambda: next(iterator, None))
            if page is None:
                return
            for item in page.get("Contents", ()):
                yield ObjectInfo(
                    key=item["Key"][len(self.prefix) :],
                    size=int(item["Size"]),
                    modified=item["LastModified"].astimezone(UTC),
                )

    def delete(self, key: str) -> None:
        name = self._name(key)
        self._call(key, lambda: self.client.delete_object(Bucket=self.bucket, Key=name))

    def url(self, key: str, *, expires_s: int = 3600) -> str:
        if not 1 <= expires_s <= MAX_PRESIGN_S:
            raise ObjectStoreError(f"expires_s must be 1..{MAX_PRESIGN_S}, got {expires_s}")
        name = self._name(key)
        return str(
            self._call(
                key,
                lambda: self.client.generate_presigned_url(
                    "get_object", Params={"Bucket": self.bucket, "Key": name}, ExpiresIn=expires_s
                ),
            )
        )

    def _ensure_bucket(self) -> None:
        from botocore.exceptions import ClientError

        try:
            self.client.head_bucket(Bucket=self.bucket)
        except ClientError as exc:
            if _code(exc) not in _MISSING_CODES | {"NoSuchBucket"}:
                raise ObjectStoreError(f"cannot reach bucket {self.bucket!r}: {exc}") from exc
            self._call(self.bucket, lambda: self.client.create_bucket(Bucket=self.bucket))
        except Exception as exc:  # botocore's connection errors share no useful base
            raise ObjectStoreError(f"cannot reach bucket {self.bucket!r}: {exc}") from exc

    def _call(self, key: str, operation: Callable[[], T]) -> T:
        from botocore.exceptions import BotoCoreError, ClientError

        try:
            return operation()
        except ClientError as exc:
            if _code(exc) in _MISSING_CODES:
                raise ObjectNotFoundError(
                    f"no object {key!r} in s3://{self.bucket}/{self.prefix}"
                ) from None
            raise ObjectStoreError(f"S3 request for {key!r} failed: {exc}") from exc
        except (BotoCoreError, OSError) as exc:
            raise ObjectStoreError(f"S3 request for {key!r} failed: {exc}") from exc


class _StreamingReader(io.RawIOBase):
    """botocore's StreamingBody as a raw stream, so it can be buffered and used with ``with``."""

    def __init__(self, body: StreamingBody) -> None:
        self._body = body

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        from botocore.exceptions import BotoCoreError

        try:
            chunk = self._body.read(len(buffer))
        except (BotoCoreError, OSError) as exc:
            raise ObjectStoreError(f"S3 read failed: {exc}") from exc
        buffer[: len(chunk)] = chunk
        return len(chunk)

    def close(self) -> None:
        if not self.closed:
            self._body.close()
        super().close()


def _code(exc: ClientError) -> str:
    return str(exc.response.get("Error", {}).get("Code", ""))
