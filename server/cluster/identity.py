"""Who this server is among those sharing the database."""

from __future__ import annotations

import os
import secrets
import socket
from pathlib import Path

from server.settings import TandemSettings

ID_FILE = "server.id"


def server_id(settings: TandemSettings) -> str:
    """``TANDEM_SERVER_ID``, else the id kept in the data directory (made on first start:
    ``<hostname>-<8 hex>``). Stable across restarts, so a restarted server recognises the
    sessions it ran; distinct per data directory, so two servers never share one by accident."""
    if settings.server_id:
        return settings.server_id
    path = Path(settings.data_dir) / ID_FILE
    try:
        kept = path.read_text().strip()
        if kept:
            return kept
    except FileNotFoundError:
        pass
    host = "".join(c if c.isalnum() or c in "-." else "-" for c in socket.gethostname())[:40]
    made = f"{host or 'server'}-{secrets.token_hex(4)}"
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_suffix(".tmp")
    temporary.write_text(made + "\n")
    os.replace(temporary, path)
    return made


def public_url(settings: TandemSettings) -> str:
    """The base URL clients and other servers reach this server at."""
    if settings.public_url:
        return settings.public_url
    host = "127.0.0.1" if settings.host in ("0.0.0.0", "", "::") else settings.host
    return f"http://{host}:{settings.port}"


def websocket_base(http_url: str) -> str:
    """``http(s)://`` -> ``ws(s)://`` for the same place."""
    if http_url.startswith("https://"):
        return "wss://" + http_url.removeprefix("https://")
    return "ws://" + http_url.removeprefix("http://")
