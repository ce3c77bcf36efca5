"""The retraining tests run on SQLite + the local store and on PostgreSQL + S3 (moto)."""

from tests.fixtures.postgres import postgres_server  # noqa: F401  (fixture)
from tests.storage.objectstore.conftest import s3_endpoint  # noqa: F401  (fixture)
