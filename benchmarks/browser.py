"""Debian's Chromium driven by Playwright, as the browser tests and the dashboard benchmark
use it: no browser download, flags for a closed network, root-safe.

Playwright starts Chromium with a fresh temporary profile (--user-data-dir) of its own and
adds --headless; the flags below keep it from calling out (background networking, component
updates, sync, QUIC), and --no-sandbox lets it run as root.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
from typing import Any

FLAGS = ("--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync")


def chromium_path() -> str | None:
    """Debian's chromium (or HEVHIL_CHROMIUM), None where there is none."""
    found = os.environ.get("HEVHIL_CHROMIUM") or shutil.which("chromium")
    return found if found and os.access(found, os.X_OK) else None


def missing() -> str | None:
    """Why no browser can be driven here (one line), None when one can."""
    if importlib.util.find_spec("playwright") is None:
        return "Playwright is not installed: pip install 'hevhil[browser-test]'"
    if chromium_path() is None:
        return "Chromium is not installed: apt-get install chromium"
    return None


def launch(playwright: Any) -> Any:
    """A headless Chromium browser from a started `sync_playwright()`."""
    return playwright.chromium.launch(executable_path=chromium_path(), headless=True,
                                      args=list(FLAGS))
