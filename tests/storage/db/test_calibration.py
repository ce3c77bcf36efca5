"""Calibration per (operator, device kind, device model): saved, replaced, reused, validated."""

from __future__ import annotations

import math

import pytest

from storage.db import Database, get_calibration, get_operator_by_name, save_calibration
from storage.errors import InvalidValueError, NotFoundError

YAW_90 = (0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)


def test_saved_calibration_is_read_back_next_time(database: Database) -> None:
    with database.transaction() as tx:
        saved = save_calibration(tx, operator="alice", device_kind="vr_hand",
                                 device_model="Quest 3", rotation=YAW_90, scale=1.5,
                                 offsets={"grip_to_wrist": [0.0, -0.02, 0.05]})
    # A new transaction (as a later start would) sees the same values.
    with database.read() as tx:
        loaded = get_calibration(tx, operator="alice", device_kind="vr_hand",
                                 device_model="Quest 3")
        assert get_operator_by_name(tx, "alice").name == "alice"  # created on first save
    assert loaded.rotation == YAW_90 and loaded.scale == 1.5
    assert loaded.offsets == {"grip_to_wrist": [0.0, -0.02, 0.05]}
    assert loaded.updated_at == saved.updated_at


def test_saving_again_replaces_and_devices_are_kept_apart(database: Database) -> None:
    with database.transaction() as tx:
        save_calibration(tx, operator="bob", device_kind="spacemouse", scale=2.0)
        save_calibration(tx, operator="bob", device_kind="spacemouse", scale=0.5,
                         offsets={"bias": [1, 2, 3, 0, 0, 0]})
        save_calibration(tx, operator="bob", device_kind="gamepad", device_model="xbox", scale=3)
        save_calibration(tx, operator="carol", device_kind="spacemouse", scale=4.0)
    with database.read() as tx:
        mouse = get_calibration(tx, operator="bob", device_kind="spacemouse")
        assert (mouse.scale, mouse.offsets) == (0.5, {"bias": [1, 2, 3, 0, 0, 0]})
        assert get_calibration(tx, operator="bob", device_kind="gamepad",
                               device_model="xbox").scale == 3.0
        assert get_calibration(tx, operator="carol", device_kind="spacemouse").scale == 4.0
        with pytest.raises(NotFoundError, match="no calibration"):
            get_calibration(tx, operator="bob", device_kind="gamepad", device_model="ps5")
        with pytest.raises(NotFoundError, match="no operator"):
            get_calibration(tx, operator="dave", device_kind="gamepad")


@pytest.mark.parametrize(("field", "value", "match"), [
    ("rotation", [1.0] * 9, "orthonormal"),
    ("rotation", [1.0, 0, 0, 0, 1, 0, 0, 0, -1], "reflection"),
    ("rotation", [1.0, 0, 0], "9 finite"),
    ("rotation", [math.nan] * 9, "9 finite"),
    ("scale", 0.0, "scale"),
    ("scale", math.inf, "scale"),
    ("offsets", ["not", "a", "dict"], "offsets"),
    ("device_kind", "Bad Kind", "device kind"),
])
def test_bad_calibrations_are_refused(database: Database, field: str, value: object,
                                      match: str) -> None:
    arguments: dict[str, object] = {"operator": "erin", "device_kind": "controller"}
    arguments[field] = value
    with database.transaction() as tx, pytest.raises(InvalidValueError, match=match):
        save_calibration(tx, **arguments)  # type: ignore[arg-type]
