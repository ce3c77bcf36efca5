import time
import uuid

import pytest

from storage.db.ids import id_timestamp_ms, new_id


def test_new_id_is_an_rfc9562_version_7_uuid() -> None:
    value = new_id()
    assert value.version == 7
    assert value.variant == uuid.RFC_4122


def test_ids_carry_the_creation_millisecond() -> None:
    before = time.time_ns() // 1_000_000
    value = new_id()
    after = time.time_ns() // 1_000_000
    assert before <= id_timestamp_ms(value) <= after + 1  # +1: the counter may roll into next ms


def test_ids_from_one_process_sort_in_creation_order_and_never_repeat() -> None:
    ids = [new_id() for _ in range(20_000)]  # many per millisecond: exercises the counter
    assert ids == sorted(ids)
    assert len(set(ids)) == len(ids)
    assert [str(value) for value in ids] == sorted(str(value) for value in ids)


def test_timestamp_of_a_non_v7_uuid_is_refused() -> None:
    with pytest.raises(ValueError, match="version-4"):
        id_timestamp_ms(uuid.uuid4())
