import pytest

from storage.errors import InvalidObjectKeyError, ObjectStoreError
from storage.objectstore import MAX_KEY_BYTES, validate_key
from storage.objectstore.base import validate_prefix


@pytest.mark.parametrize(
    "key",
    ["a", "recordings/0195/ep-1.mcap", "ckpt/grasp@3.pt", "with space/é.txt", "x" * MAX_KEY_BYTES],
)
def test_clean_keys_are_accepted(key: str) -> None:
    assert validate_key(key) == key


@pytest.mark.parametrize(
    "key",
    [
        "",
        "/abs",
        "trailing/",
        "a//b",
        "../etc/passwd",
        "a/../b",
        "./a",
        "a/.hidden",
        ".incoming/x",
        "back\\slash",
        "nul\x00",
        "tab\tkey",
        "x" * (MAX_KEY_BYTES + 1),
        None,
        7,
    ],
)
def test_dirty_keys_are_refused(key: object) -> None:
    with pytest.raises(InvalidObjectKeyError):
        validate_key(key)  # type: ignore[arg-type]


def test_key_errors_are_object_store_errors_and_value_errors() -> None:
    assert issubclass(InvalidObjectKeyError, ObjectStoreError)
    assert issubclass(InvalidObjectKeyError, ValueError)


@pytest.mark.parametrize("prefix", ["", "recordings/", "recordings/01", "a"])
def test_prefixes_may_end_with_a_slash(prefix: str) -> None:
    assert validate_prefix(prefix) == prefix


@pytest.mark.parametrize("prefix", ["/", "../", "a//"])
def test_bad_prefixes_are_refused(prefix: str) -> None:
    with pytest.raises(InvalidObjectKeyError):
        validate_prefix(prefix)
