import uuid

import pytest

from storage.db import (
    Database,
    create_operator,
    ensure_operator,
    get_device,
    get_operator,
    get_operator_by_name,
    list_devices,
    list_operators,
    register_device,
)
from storage.errors import ConflictError, InvalidValueError, NotFoundError


def test_operators_are_unique_by_name(database: Database) -> None:
    with database.transaction() as tx:
        alice = create_operator(tx, "alice", display_name="Alice A.")
        with pytest.raises(ConflictError, match="alice"):
            create_operator(tx, "alice")
        # The failed insert must not poison the transaction (savepoint): keep working.
        create_operator(tx, "bob")
    with database.read() as tx:
        assert [op.name for op in list_operators(tx)] == ["alice", "bob"]
        assert get_operator(tx, alice.id).display_name == "Alice A."
        assert get_operator_by_name(tx, "bob").name == "bob"
        with pytest.raises(NotFoundError):
            get_operator_by_name(tx, "carol")
        with pytest.raises(NotFoundError):
            get_operator(tx, uuid.uuid4())
        with pytest.raises(InvalidValueError, match="UUID"):
            get_operator(tx, "nope")


def test_ensure_operator_creates_once(database: Database) -> None:
    with database.transaction() as tx:
        first = ensure_operator(tx, "dana")
        again = ensure_operator(tx, "dana")
    assert first.id == again.id


def test_device_registration_is_idempotent_per_operator(database: Database) -> None:
    with database.transaction() as tx:
        alice = create_operator(tx, "alice")
        headset = register_device(tx, kind="vr_hands", name="quest3-01", operator_id=alice.id)
    with database.transaction() as tx:
        # The next start looks the device up again and finds the same row.
        same = register_device(tx, kind="vr_hands", name="quest3-01", operator_id=alice.id)
        shared = register_device(tx, kind="controller", name="bench-left")
    assert same.id == headset.id
    with database.read() as tx:
        assert get_device(tx, shared.id).operator_id is None
        assert [d.name for d in list_devices(tx, operator_id=alice.id)] == ["quest3-01"]
        assert len(list_devices(tx)) == 2


def test_bad_device_input_is_refused(database: Database) -> None:
    with database.transaction() as tx:
        with pytest.raises(InvalidValueError):
            register_device(tx, kind="VR Hands", name="x")
        with pytest.raises(NotFoundError):
            register_device(tx, kind="controller", name="x", operator_id=uuid.uuid4())
