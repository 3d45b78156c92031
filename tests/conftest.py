"""Shared fixtures. Real data lives in ``$EADEX_SHARED`` (set by .ci/run); tests that need it skip without it."""

from __future__ import annotations

from pathlib import Path

import pytest
from gl_helpers import gl_unavailable

from eadex.paths import shared_dir


@pytest.fixture(scope="session")
def shared() -> Path:
    """Path of the shared test data (``../shared``); skips the test when unavailable."""
    d = shared_dir()
    if d is None:
        pytest.skip("EADEX_SHARED not set: real test data unavailable")
    return d


@pytest.fixture(scope="session")
def gl_ok() -> None:
    """Skips the test when no subprocess can render offscreen with MuJoCo (probed once)."""
    why = gl_unavailable()
    if why is not None:
        pytest.skip(why)


#: Contract tests that a backend runs as a reduced variant elsewhere (CPU time): (test file, test,
#: backend) -> the variant that replaces it. The variant makes the same assertions.
REPLACED: dict[tuple[str, str, str], str] = {
    ("test_backend_contract.py", "test_pd_target_reached", "mujoco_warp"): (
        "tests/test_mujoco_warp.py::test_pd_targets_reached_batched (the four PD cases as four "
        "worlds of one backend: one 2 s run instead of four on Warp's CPU device)"
    ),
}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip the :data:`REPLACED` contract cases, naming their replacement."""
    for item in items:
        params = getattr(getattr(item, "callspec", None), "params", {})
        key = (item.path.name, getattr(item, "originalname", item.name), str(params.get("backend_name")))
        if key in REPLACED:
            item.add_marker(pytest.mark.skip(reason=f"replaced by {REPLACED[key]}"))
