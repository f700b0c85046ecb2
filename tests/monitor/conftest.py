"""Fixtures shared by the monitor tests."""

from __future__ import annotations

import signal

import pytest

from tests.monitor.demokit import StoppedDemo, run_stopped_demo


@pytest.fixture(scope="session")
def served_demo(tmp_path_factory: pytest.TempPathFactory) -> StoppedDemo:
    """The whole demo with ``--serve``, stopped by SIGTERM (the way a service manager or `kill`
    stops it) once it serves: read by test_demo (the story) and test_demo_serve (the stop).
    Read only: the tests that write (a second demo run) use their own directories."""
    work = tmp_path_factory.mktemp("served-demo") / "demo"
    return run_stopped_demo(work, signal.SIGTERM, r"^serving: ")
