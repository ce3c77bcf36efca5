"""Session tokens: what an operator pastes on a command line must parse as a value."""

from __future__ import annotations

from server.cli import build_parser
from server.sessions.session import new_operator_token


def test_operator_tokens_pass_through_the_command_line_parser_unchanged() -> None:
    # URL-safe base64 tokens began with "-" once in 64; argparse then took the token for an
    # option and `tandem operator --token <token>` failed with a usage error (a flaky CI test).
    parser = build_parser()
    tokens = [new_operator_token() for _ in range(2000)]
    for token in tokens:
        args = parser.parse_args(["operator", "--sim", "--session", "s", "--token", token])
        assert args.token == token
    assert len(set(tokens)) == len(tokens)
    assert all(len(bytes.fromhex(token)) == 24 for token in tokens)  # 192 random bits
