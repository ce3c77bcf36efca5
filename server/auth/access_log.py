"""The access log never holds a credential from a URL.

No Tandem client puts a secret in a query string (the operator page reads its token from the
URL's fragment, which browsers never send), but an old bookmark or a hand-typed URL may still
carry ``?token=...``, and uvicorn logs every request's path with its query. `RedactingFilter`,
on uvicorn's access and error loggers, replaces the value of every query parameter whose name
says credential (``token``, ``key``, ``secret``, ``password``, ``auth``, in any spelling) with
``[redacted]`` before the line is written.
"""

from __future__ import annotations

import logging
import re

LOGGERS = ("uvicorn.access", "uvicorn.error")
REDACTED = "[redacted]"
_CREDENTIAL = re.compile(
    r"([?&;](?:[^=&;#\s]*?(?:token|key|secret|passw|auth|credential)[^=&;#\s]*)=)[^&;#\s\"]*",
    re.IGNORECASE)


def redact(text: str) -> str:
    """The text with every credential-like query value replaced."""
    return _CREDENTIAL.sub(rf"\1{REDACTED}", text) if "?" in text else text


class RedactingFilter(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.args, tuple) and record.args:
            record.args = tuple(redact(a) if isinstance(a, str) else a for a in record.args)
        if isinstance(record.msg, str):
            record.msg = redact(record.msg)
        return True


def install_redacting_filter() -> None:
    """Idempotent; stays on the loggers through uvicorn's logging configuration (which replaces
    handlers, not filters)."""
    for name in LOGGERS:
        logger = logging.getLogger(name)
        if not any(isinstance(f, RedactingFilter) for f in logger.filters):
            logger.addFilter(RedactingFilter())
