import pytest

from clients.session import ClientError, http_base, operator_ws_url


def test_one_base_url_gives_both_roots() -> None:
    assert http_base("http://127.0.0.1:8000/") == "http://127.0.0.1:8000"
    assert http_base("ws://host:1") == "http://host:1"
    assert http_base("wss://host/prefix") == "https://host/prefix"
    assert operator_ws_url("http://127.0.0.1:8000", "abc") == (
        "ws://127.0.0.1:8000/api/v1/sessions/abc/operator")
    assert operator_ws_url("https://h/p/", "a b") == "wss://h/p/api/v1/sessions/a%20b/operator"


@pytest.mark.parametrize("bad", ["127.0.0.1:8000", "ftp://h", "http://", ""])
def test_bad_urls_are_refused(bad: str) -> None:
    with pytest.raises(ClientError):
        operator_ws_url(bad, "abc")


def test_empty_session_id_is_refused() -> None:
    with pytest.raises(ClientError):
        operator_ws_url("http://h:1", "")
