"""Credential-like query values never reach the access log."""

from __future__ import annotations

import logging

import pytest

from server.auth.access_log import REDACTED, RedactingFilter, install_redacting_filter, redact


@pytest.mark.parametrize(("path", "expected"), [
    ("/web/?session=abc&token=s3cret", f"/web/?session=abc&token={REDACTED}"),
    ("/x?api_key=k1&resume_token=r1&apiKey=k2", f"/x?api_key={REDACTED}&resume_token="
                                                f"{REDACTED}&apiKey={REDACTED}"),
    ("/x?TOKEN=a;secret=b&Authorization=c", f"/x?TOKEN={REDACTED};secret={REDACTED}"
                                            f"&Authorization={REDACTED}"),
    ("/x?password=p#frag", f"/x?password={REDACTED}#frag"),
    ("/api/v1/sessions?limit=5&operator=alice", "/api/v1/sessions?limit=5&operator=alice"),
    ("/no/query/token=x", "/no/query/token=x"),
])
def test_redact(path: str, expected: str) -> None:
    assert redact(path) == expected


def test_the_filter_rewrites_uvicorn_access_lines() -> None:
    record = logging.LogRecord("uvicorn.access", logging.INFO, __file__, 1,
                               '%s - "%s %s HTTP/%s" %d',
                               ("127.0.0.1:5000", "GET", "/web/?token=s3cret", "1.1", 200), None)
    assert RedactingFilter().filter(record)
    assert "s3cret" not in record.getMessage() and REDACTED in record.getMessage()


def test_installing_twice_is_once() -> None:
    install_redacting_filter()
    install_redacting_filter()
    for name in ("uvicorn.access", "uvicorn.error"):
        filters = logging.getLogger(name).filters
        assert sum(isinstance(f, RedactingFilter) for f in filters) == 1
