"""The operator socket's Origin rule: same origin, the configured ones, or none at all."""

from __future__ import annotations

import pytest

from server.auth.origin import origin_allowed

ALLOWED = ["https://lab.example:8443", "null"]


@pytest.mark.parametrize(("origin", "host", "allowed"), [
    (None, "127.0.0.1:8000", True),  # a native client
    ("http://127.0.0.1:8000", "127.0.0.1:8000", True),  # the server's own page
    ("http://LOCALHOST:8000", "localhost:8000", True),
    ("http://tandem.lab", "tandem.lab:80", True),  # default ports are the same origin
    ("https://tandem.lab:443", "tandem.lab", True),
    ("https://lab.example:8443", "127.0.0.1:8000", True),  # configured
    ("https://lab.example:8443/", "127.0.0.1:8000", True),
    ("http://evil.example", "127.0.0.1:8000", False),
    ("http://127.0.0.1:9000", "127.0.0.1:8000", False),  # another port is another origin
    ("http://127.0.0.1:8000.evil.example", "127.0.0.1:8000", False),
    ("ftp://127.0.0.1:8000", "127.0.0.1:8000", False),
    ("garbage", "127.0.0.1:8000", False),
    ("http://127.0.0.1:8000", None, False),
])
def test_origins(origin: str | None, host: str | None, allowed: bool) -> None:
    assert origin_allowed(origin, host, ALLOWED[:1]) is allowed


def test_null_only_when_listed() -> None:
    assert origin_allowed("null", "127.0.0.1:8000", []) is False
    assert origin_allowed("null", "127.0.0.1:8000", ALLOWED) is True
