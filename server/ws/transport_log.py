"""Client faults the WebSocket transport logs: one WARNING line each, never a traceback.

uvicorn's WebSocket protocol (``websockets_sansio_impl``) logs a text frame that is not UTF-8 with
``logger.exception`` (an ERROR and a traceback for every such frame) before it closes with 1007,
and websockets logs refused handshakes and frames at DEBUG with their traceback. Both are the
client's fault, not the server's, so `ClientFaultFilter` (installed on ``uvicorn.error``, the
logger both use) rewrites them: the UTF-8 one becomes a WARNING line, the others lose their
traceback. Everything else passes untouched.
"""

from __future__ import annotations

import logging

TRANSPORT_LOGGER = "uvicorn.error"
_INVALID_UTF8 = "Invalid UTF-8 sequence received from client."


class ClientFaultFilter(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        if record.msg == _INVALID_UTF8:
            record.levelno, record.levelname = logging.WARNING, logging.getLevelName(
                logging.WARNING)
            record.msg = "a client sent a text frame that is not UTF-8: closed with 1007"
            record.args = ()
            _drop_traceback(record)
        elif (record.levelno <= logging.DEBUG and record.exc_info is not None
              and isinstance(record.msg, str) and record.msg.startswith("! ")):
            # websockets' "! invalid handshake", "! no valid HTTP request" and the like.
            _drop_traceback(record)
        return True


def _drop_traceback(record: logging.LogRecord) -> None:
    """The exception's one-line summary instead of its traceback (the message formatted first, so
    that a ``%`` in the exception's text cannot break it)."""
    message = record.getMessage()
    # `exc_info` is a (type, value, traceback) tuple, None, or False (``log(..., exc_info=False)``).
    exc = record.exc_info[1] if record.exc_info else None
    if exc is not None:
        message = f"{message} ({type(exc).__name__}: {exc})"
    record.msg, record.args = message.replace("\n", " "), ()
    record.exc_info = None
    record.exc_text = None
    record.stack_info = None


def install_client_fault_filter() -> None:
    """Idempotent. Filters stay on a logger through uvicorn's ``dictConfig`` (it replaces
    handlers, not filters), so installing this when the app is built is enough."""
    logger = logging.getLogger(TRANSPORT_LOGGER)
    if not any(isinstance(f, ClientFaultFilter) for f in logger.filters):
        logger.addFilter(ClientFaultFilter())
