"""Headless Chromium for the page tests: the Debian ``chromium`` package driven by playwright.

Never ``playwright install``: the browser comes from apt (``scripts/setup.sh`` installs it), so
nothing is downloaded at test time. Without it the page tests skip on a developer machine and
fail under CI (``CI`` set), like the PostgreSQL tests.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import NoReturn

import pytest

from tests.fixtures import services

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run",
]


def unavailable(reason: str) -> NoReturn:
    services.unavailable("Chromium", reason, "scripts/setup.sh installs it from Debian's packages")


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        unavailable("playwright is not installed (pip install -e '.[dev]')")
    if not CHROMIUM.exists():
        unavailable(f"{CHROMIUM} is missing (apt-get install chromium)")
    with sync_playwright() as playwright:
        instance = playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            yield instance
        finally:
            instance.close()
