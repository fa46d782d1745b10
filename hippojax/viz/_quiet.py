"""Silence viser's rich banners ("viser" URL panel, "Server stopped") where we print our own line."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator


@contextlib.contextmanager
def quiet(enabled: bool = True) -> Iterator[None]:
    """Swallow stdout inside the block when ``enabled`` (viser's rich console writes there)."""
    if not enabled:
        yield
        return
    with contextlib.redirect_stdout(io.StringIO()):
        yield
