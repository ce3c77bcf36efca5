"""The backup tests use the object-store tests' S3 server (moto on loopback)."""

from tests.storage.objectstore.conftest import s3_endpoint  # noqa: F401 - a fixture
