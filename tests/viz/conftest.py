"""Browser fixtures for the viewer tests: Debian's chromium, headless, driven by playwright.

Never downloads a browser. If chromium is missing or cannot start, the tests that need it
fail with the reason (CI installs it; a skipped browser test would hide a broken viewer).
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
# Where the screenshot for the review goes (gitignored).
RUNS = Path(__file__).resolve().parents[2] / "runs"


@pytest.fixture(scope="session")
def browser_context():
    """A fresh-profile headless chromium context (1024x640)."""
    os.environ.setdefault("PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD", "1")
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"chromium not found at {CHROMIUM}: apt-get install -y chromium (browser tests must not skip)")
    from playwright.sync_api import sync_playwright

    profile = tempfile.mkdtemp(prefix="hippojax-chromium-")
    pw = sync_playwright().start()
    try:
        ctx = pw.chromium.launch_persistent_context(
            profile,
            executable_path=CHROMIUM,
            headless=True,
            args=CHROMIUM_ARGS,
            viewport={"width": 1024, "height": 640},
        )
    except Exception as e:
        pw.stop()
        shutil.rmtree(profile, ignore_errors=True)
        pytest.fail(f"chromium at {CHROMIUM} did not start: {e}")
    yield ctx
    ctx.close()
    pw.stop()
    shutil.rmtree(profile, ignore_errors=True)


class PageErrors(list):
    """Uncaught page exceptions and console errors seen by a page."""


def open_page(ctx, url: str):
    """A new page at ``url`` that records page errors and console errors."""
    page = ctx.new_page()
    # SwiftShader shares the CPU with everything else running; a loaded 2-core machine renders at
    # ~1 frame/s, and screenshots wait for a frame.
    page.set_default_timeout(60_000)
    errors = PageErrors()
    page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
    page.on("console", lambda m: errors.append(f"console.{m.type}: {m.text}") if m.type == "error" else None)
    page.on("response", lambda r: errors.append(f"HTTP {r.status}: {r.url}") if r.status >= 400 else None)
    page.goto(url)
    return page, errors
