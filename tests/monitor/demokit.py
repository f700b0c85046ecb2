"""One `calwatch demo --serve` run, stopped by SIGTERM once it serves, shared by the demo tests.

The story's assertions (test_demo) and the stop's (test_demo_serve) read the same run: the demo
takes about a minute, and ``--serve`` differs from a plain run only in waiting at the end.
"""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from tests.conftest import REPO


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


def wait_line(
    proc: subprocess.Popen[str], pattern: str, timeout_s: float, seen: list[str]
) -> re.Match[str]:
    """Read ``proc``'s output (into ``seen``) up to a line matching ``pattern``."""
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            raise AssertionError(f"demo ended before {pattern!r}:\n{''.join(seen)}")
        seen.append(line)
        m = re.search(pattern, line)
        if m:
            return m
    raise AssertionError(f"no {pattern!r} within {timeout_s} s:\n{''.join(seen)}")


@dataclass(frozen=True)
class StoppedDemo:
    """A demo stopped by ``signal`` once ``when`` was printed: its whole output, exit code, the
    daemon it ran (alive with its port taken just before the signal, checked) and its workdir."""

    workdir: Path
    out: str
    returncode: int
    daemon: int
    port: int


def run_stopped_demo(workdir: Path, sig: signal.Signals, when: str) -> StoppedDemo:
    proc = subprocess.Popen(
        [sys.executable, "-m", "cli", "demo", "--serve", "--workdir", str(workdir)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,  # only the demo gets the signal, not its daemon
    )
    seen: list[str] = []
    try:
        port = int(wait_line(proc, r"on 127\.0\.0\.1:(\d+)", 300, seen).group(1))
        wait_line(proc, when, 300, seen)
        (daemon,) = daemon_children(proc.pid)
        assert alive(daemon) and not port_free(port)
        proc.send_signal(sig)
        rest, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return StoppedDemo(workdir, "".join(seen) + rest, proc.returncode, daemon, port)
