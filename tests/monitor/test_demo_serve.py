"""`calwatch demo --serve` stopped by a signal stops its daemon: the child gone, the port free."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest

from tests.monitor.demokit import StoppedDemo, alive, port_free, run_stopped_demo

pytestmark = pytest.mark.slow


@pytest.mark.parametrize(
    ("sig", "when", "code"),
    [
        # the way a service manager or `kill` stops it: the session's served demo (test_demo
        # reads the same run's story)
        (signal.SIGTERM, r"^serving: ", 0),
        (signal.SIGINT, r"first shift check: ", 1),  # Ctrl-C mid-story: aborted
    ],
)
def test_a_stopped_demo_stops_its_daemon(
    request: pytest.FixtureRequest, tmp_path: Path, sig: signal.Signals, when: str, code: int
) -> None:
    if sig is signal.SIGTERM:
        run: StoppedDemo = request.getfixturevalue("served_demo")
    else:
        run = run_stopped_demo(tmp_path / "demo", sig, when)
    assert run.returncode == code, run.out
    deadline = time.monotonic() + 5
    while alive(run.daemon) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not alive(run.daemon), f"daemon {run.daemon} still running after the demo stopped"
    assert port_free(run.port)
