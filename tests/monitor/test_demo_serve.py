"""`calwatch demo --serve` stopped by a signal stops its daemon: the child gone, the port free."""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import REPO

pytestmark = pytest.mark.slow


def daemon_children(pid: int) -> list[int]:
    """The ``calwatch ... daemon`` children of ``pid``."""
    path = Path(f"/proc/{pid}/task/{pid}/children")
    kids = [int(c) for c in path.read_text().split()] if path.exists() else []
    return [k for k in kids if b"\0daemon" in Path(f"/proc/{k}/cmdline").read_bytes()]


def alive(pid: int) -> bool:
    """Running, not a zombie waiting for its parent."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def port_free(port: int) -> bool:
    """Nothing listens on ``port``: connecting is refused and a server can bind it (with
    SO_REUSEADDR, as uvicorn does: the closed connections' TIME_WAIT does not count)."""
    with socket.socket() as c:
        if c.connect_ex(("127.0.0.1", port)) == 0:
            return False
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


def wait_line(proc: subprocess.Popen[str], pattern: str, timeout_s: float) -> re.Match[str]:
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout_s
    seen = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            raise AssertionError(f"demo ended before {pattern!r}:\n{''.join(seen)}")
        seen.append(line)
        m = re.search(pattern, line)
        if m:
            return m
    raise AssertionError(f"no {pattern!r} within {timeout_s} s:\n{''.join(seen)}")


@pytest.mark.parametrize(
    ("sig", "when", "code"),
    [
        (signal.SIGTERM, r"^serving: ", 0),  # the way a service manager or `kill` stops it
        (signal.SIGINT, r"first shift check: ", 1),  # Ctrl-C mid-story: aborted
    ],
)
def test_a_stopped_demo_stops_its_daemon(
    tmp_path: Path, sig: signal.Signals, when: str, code: int
) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "cli", "demo", "--serve", "--workdir", str(tmp_path / "demo")],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,  # only the demo gets the signal, not its daemon
    )
    try:
        port = int(wait_line(proc, r"on 127\.0\.0\.1:(\d+)", 300).group(1))
        wait_line(proc, when, 300)
        (daemon,) = daemon_children(proc.pid)
        assert alive(daemon) and not port_free(port)
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == code, out
    deadline = time.monotonic() + 5
    while alive(daemon) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not alive(daemon), f"daemon {daemon} still running after the demo stopped"
    assert port_free(port)
