"""Object stores: where recordings, checkpoints and exports live.

``open_object_store(settings.object_store_url)`` gives a :class:`LocalObjectStore` for a path
(the embedded default) or an :class:`S3ObjectStore` for ``s3://bucket/prefix?endpoint_url=...``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from storage.objectstore.base import MAX_KEY_BYTES, ObjectInfo, ObjectStore, validate_key
from storage.objectstore.factory import open_object_store
from storage.objectstore.local import LocalObjectStore

if TYPE_CHECKING:
    from storage.objectstore.s3 import S3ObjectStore

__all__ = [
    "MAX_KEY_BYTES",
    "LocalObjectStore",
    "ObjectInfo",
    "ObjectStore",
    "S3ObjectStore",
    "open_object_store",
    "validate_key",
]


def __getattr__(name: str) -> Any:
    # S3ObjectStore's module is cheap, but keeping it lazy keeps boto3 out of local-only
    # processes entirely (nothing below storage.objectstore.s3 is imported until asked for).
    if name == "S3ObjectStore":
        from storage.objectstore.s3 import S3ObjectStore

        return S3ObjectStore
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
