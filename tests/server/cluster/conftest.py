"""The cluster tests run on one real PostgreSQL and the object-store tests' S3 server (moto)."""

from tests.fixtures.postgres import postgres_server  # noqa: F401 - a fixture
from tests.storage.objectstore.conftest import s3_endpoint  # noqa: F401 - a fixture
