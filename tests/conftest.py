"""Shared fixtures. Real data lives in ``$EADEX_SHARED`` (set by .ci/run); tests that need it skip without it."""

from __future__ import annotations

from pathlib import Path

import pytest

from eadex.paths import shared_dir


@pytest.fixture(scope="session")
def shared() -> Path:
    """Path of the shared test data (``../shared``); skips the test when unavailable."""
    d = shared_dir()
    if d is None:
        pytest.skip("EADEX_SHARED not set: real test data unavailable")
    return d
