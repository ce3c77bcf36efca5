"""Row ids: UUIDv7 (RFC 9562), so ids sort by creation time.

Why UUIDs: episodes are created by several processes (and, scaled out, several machines) and their
ids name recording objects, so ids must be unique without asking the database. Why version 7:
the leading 48-bit millisecond timestamp keeps B-tree inserts local and makes ``ORDER BY id``
follow creation order, unlike random version-4 ids. Python 3.11's :mod:`uuid` has no uuid7.
"""

from __future__ import annotations

import os
import threading
import time
import uuid

_lock = threading.Lock()
_last_ms = 0
_last_counter = 0
_COUNTER_BITS = 12  # RFC 9562 "rand_a": used as a counter so ids from one process stay ordered


def new_id() -> uuid.UUID:
    """A fresh UUIDv7: 48-bit Unix milliseconds, a 12-bit counter within the ms, 62 random bits."""
    global _last_ms, _last_counter
    with _lock:
        now_ms = time.time_ns() // 1_000_000
        if now_ms > _last_ms:
            _last_ms = now_ms
            _last_counter = int.from_bytes(os.urandom(2), "big") & 0x3FF  # leave room to count
        else:
            # Same millisecond (or the clock stepped back): keep ordering by counting up.
            _last_counter += 1
            if _last_counter >= 1 << _COUNTER_BITS:
                _last_ms += 1
                _last_counter = 0
        ms, counter = _last_ms, _last_counter
    rand_b = int.from_bytes(os.urandom(8), "big") & ((1 << 62) - 1)
    value = (ms & ((1 << 48) - 1)) << 80
    value |= 0x7 << 76  # version
    value |= counter << 64
    value |= 0b10 << 62  # RFC 4122/9562 variant
    value |= rand_b
    return uuid.UUID(int=value)


def id_timestamp_ms(value: uuid.UUID) -> int:
    """The Unix millisecond timestamp a UUIDv7 carries (for debugging and tests)."""
    if value.version != 7:
        raise ValueError(f"{value} is a version-{value.version} UUID, not version 7")
    return value.int >> 80
