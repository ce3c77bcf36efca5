"""`tandem serve`: the session server (REST + operator WebSockets) on uvicorn."""

from __future__ import annotations

import argparse

from server.settings import TandemSettings


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "serve", help="run the session server",
        description="Serve the REST API and the operator WebSockets. Settings come from "
                    "TANDEM_* environment variables; --host/--port override them.")
    parser.add_argument("--host", default=None, help="bind address (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=None, help="port (default 8000)")
    parser.add_argument("--log-level", default=None, help="uvicorn log level (default info)")
    parser.set_defaults(func=run)


def uvicorn_config(settings: TandemSettings):  # -> uvicorn.Config
    import uvicorn

    from server.app import create_app

    limits = settings.limits
    return uvicorn.Config(
        create_app(settings), host=settings.host, port=settings.port,
        log_level=settings.log_level,
        # The app checks max_message_bytes itself (and answers with an error first); this is the
        # transport's hard cap so that a huge frame is never buffered whole.
        ws_max_size=4 * limits.max_message_bytes,
        ws_ping_interval=limits.ping_interval_s, ws_ping_timeout=3 * limits.ping_interval_s,
        # Operator frames are small and latency-bound: compression costs more than it saves.
        ws_per_message_deflate=False,
        # uvicorn annotates this int but uses it as an asyncio timeout, where a float is fine.
        timeout_graceful_shutdown=settings.worker_stop_timeout_s + 5,  # type: ignore[arg-type]
    )


def run(args: argparse.Namespace) -> int:
    import uvicorn

    overrides = {k: v for k, v in (("host", args.host), ("port", args.port),
                                   ("log_level", args.log_level)) if v is not None}
    settings = TandemSettings(**overrides)
    server = uvicorn.Server(uvicorn_config(settings))
    server.run()
    # A refused start-up (weak secret, unreachable database, unwritable store) is logged by
    # the app; the exit status says it too.
    return 0 if server.started else 1
