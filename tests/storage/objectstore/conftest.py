"""Object-store tests run against the local store and against moto's S3 server on loopback."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

from storage.objectstore import LocalObjectStore, ObjectStore, S3ObjectStore
from tests.fixtures.services import require_module

REGION = "us-east-1"


@pytest.fixture(scope="session")
def s3_endpoint() -> Iterator[str]:
    """moto's S3-compatible HTTP server on 127.0.0.1 (a real socket, a real HTTP stack)."""
    server_module = require_module("moto.server", "an S3 server (moto)",
                                   "pip install -e '.[dev]' installs moto")
    ThreadedMotoServer = server_module.ThreadedMotoServer

    with pytest.MonkeyPatch.context() as patch:
        # boto3's credential chain needs something; moto accepts any key.
        patch.setenv("AWS_ACCESS_KEY_ID", "tandem-test")
        patch.setenv("AWS_SECRET_ACCESS_KEY", "tandem-test-secret")
        patch.setenv("AWS_DEFAULT_REGION", REGION)
        server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
        server.start()
        host, port = server.get_host_and_port()
        try:
            yield f"http://{host}:{port}"
        finally:
            server.stop()


def s3_store(endpoint: str, prefix: str = "") -> S3ObjectStore:
    return S3ObjectStore(
        f"tandem-{uuid.uuid4().hex[:12]}",
        prefix,
        endpoint_url=endpoint,
        region_name=REGION,
        aws_access_key_id="tandem-test",
        aws_secret_access_key="tandem-test-secret",
        create_bucket=True,
    )


@pytest.fixture(params=["local", "s3"])
def store(request: pytest.FixtureRequest, tmp_path: Path) -> ObjectStore:
    """A fresh, empty store of each kind (the S3 one in its own bucket, under a prefix)."""
    if request.param == "local":
        return LocalObjectStore(tmp_path / "objects")
    return s3_store(request.getfixturevalue("s3_endpoint"), prefix="lab/tandem")
