"""Shared test fixtures: the real datasets in ../shared/data, and the real services.

Tests that need a service (PostgreSQL, promtool, node) skip with a clear reason on a developer
machine without it, and fail in CI, where ``CALWATCH_REQUIRE_SERVICES=1`` is set by ``.ci/run``.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# BLAS threads fight over the CI machine's two cores and with the processes the tests start:
# one thread per process solves a hand-eye in 2.0 s instead of 3.6 s here. Set before numpy is
# first imported (pytest imports no numpy before this file), and inherited by subprocesses.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

REPO = Path(__file__).resolve().parent.parent
SHARED_DATA = Path(os.environ.get("CALWATCH_SHARED_DATA", REPO.parent / "shared" / "data"))


def require_service(available: bool, reason: str) -> None:
    """Skip (developer machine) or fail (CI) when a real service the test needs is missing."""
    if available:
        return
    if os.environ.get("CALWATCH_REQUIRE_SERVICES") == "1":
        pytest.fail(f"required service missing in CI: {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The folder of real calibration datasets beside the repository."""
    require_service(SHARED_DATA.is_dir(), f"real datasets not found at {SHARED_DATA}")
    return SHARED_DATA
