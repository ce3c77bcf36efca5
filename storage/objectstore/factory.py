"""``open_object_store``: one function from a configured location to a store."""

from __future__ import annotations

from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, unquote, urlsplit

from storage.errors import ObjectStoreError
from storage.objectstore.base import ObjectStore
from storage.objectstore.local import LocalObjectStore

# Query parameters an s3:// URL may carry, and the S3ObjectStore argument each sets.
S3_URL_OPTIONS = {
    "endpoint_url": "endpoint_url",
    "endpoint": "endpoint_url",
    "region": "region_name",
    "region_name": "region_name",
    "create_bucket": "create_bucket",
}


def open_object_store(location: str | Path, **options: Any) -> ObjectStore:
    """The store at ``location``.

    - a path or ``file:///abs/path`` -> :class:`LocalObjectStore`
    - ``s3://bucket/optional/prefix?endpoint_url=http://127.0.0.1:9000&region=us-east-1``
      -> :class:`S3ObjectStore` (``create_bucket=true`` makes a missing bucket)

    Keyword ``options`` go to the store's constructor and win over URL parameters.
    """
    if isinstance(location, Path):
        return LocalObjectStore(location, **options)
    if not isinstance(location, str) or not location.strip():
        raise ObjectStoreError(f"object store location must be a path or URL, got {location!r}")
    parts = urlsplit(location)
    scheme = parts.scheme.lower()
    if scheme == "" or (len(scheme) == 1 and location[1:3] in (":\\", ":/")):  # C:\ on Windows
        return LocalObjectStore(location, **options)
    if scheme == "file":
        if parts.netloc not in ("", "localhost"):
            raise ObjectStoreError(f"file URL with a remote host is not supported: {location}")
        return LocalObjectStore(unquote(parts.path), **options)
    if scheme == "s3":
        from storage.objectstore.s3 import S3ObjectStore

        arguments: dict[str, Any] = {}
        for name, values in parse_qs(parts.query, keep_blank_values=False).items():
            if name not in S3_URL_OPTIONS:
                raise ObjectStoreError(
                    f"unknown s3 URL parameter {name!r}; known: {', '.join(sorted(S3_URL_OPTIONS))}"
                )
            value: Any = values[-1]
            if S3_URL_OPTIONS[name] == "create_bucket":
                value = value.lower() in {"1", "true", "yes"}
            arguments[S3_URL_OPTIONS[name]] = value
        arguments.update(options)
        return S3ObjectStore(parts.netloc, unquote(parts.path), **arguments)
    raise ObjectStoreError(f"unsupported object store {location!r}: use a path, file:// or s3://")
