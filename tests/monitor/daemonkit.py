"""Run ``calwatch daemon`` as a subprocess on the virtual cell, on a free loopback port."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import httpx

from monitor.capture import open_camera
from monitor.commission import commission
from monitor.config import CameraConfig
from monitor.sim.scenarios import register_truth
from registry.store import Registry
from tests.conftest import REPO
from tests.monitor.cellkit import camera_config, migrated_sqlite

TOKEN = "s3cret-token-for-tests"

CONFIG = """
[registry]
db_url = "{url}"

[monitor]
timezone = "Europe/Berlin"

[[monitor.cameras]]
serial = "{serial}"
lens = "{lens}"
source = "sim:demo"
fiducial = "{fiducial}"
warn_mm = 1.0
alarm_mm = 2.0
warn_deg = 0.5
alarm_deg = 1.0

[[monitor.shifts]]
name = "early"
cron = "0 6 * * *"

[daemon]
host = "127.0.0.1"
port = {port}
token = "{token}"
max_request_bytes = 65536

[picklog]
directory = "{picks}"
# every frame, lossless: these tests compare what was sent with what was written (the default
# frame policy is tested in tests/monitor/picklog/test_frame_policy.py)
frame_policy = "all"
success_frame_format = "png"
success_frame_scale = 1.0
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def commissioned_db(tmp: Path) -> tuple[str, CameraConfig]:
    url = migrated_sqlite(tmp / "calwatch.db")
    cfg = camera_config()
    with Registry.open(url) as reg:
        cam = open_camera(cfg.source, time.time_ns, serial=cfg.serial, fiducial=cfg.fiducial)
        assert cam.cell is not None
        register_truth(reg, cam.cell, cfg.lens)
        commission(cfg, cam, reg, time.time_ns(), frames=8)
    return url, cfg


def write_config(tmp: Path, url: str, cfg: CameraConfig, port: int, token: str = TOKEN) -> Path:
    path = tmp / "calwatch.toml"
    path.write_text(
        CONFIG.format(
            url=url,
            serial=cfg.serial,
            lens=cfg.lens,
            fiducial=cfg.fiducial,
            port=port,
            token=token,
            picks=tmp / "picks",
        ),
        encoding="utf-8",
    )
    return path


class NotifySocket:
    """A unix datagram socket standing in for systemd's ``$NOTIFY_SOCKET``."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(str(path))
        self.sock.settimeout(0.2)
        self.messages: list[str] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                self.messages.append(self.sock.recv(4096).decode())
            except TimeoutError:
                continue

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.sock.close()


@dataclass
class Daemon:
    proc: subprocess.Popen[bytes]
    base: str
    log: Path
    db_url: str = ""
    config: Path | None = None
    port: int = 0

    def client(self, token: str | None = TOKEN) -> httpx.Client:
        headers = {} if token is None else {"Authorization": f"Bearer {token}"}
        return httpx.Client(base_url=self.base, headers=headers, timeout=30.0)

    def stop(self, timeout_s: float = 30.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        return self.proc.wait(timeout_s)

    def output(self) -> str:
        return self.log.read_text(encoding="utf-8", errors="replace")


def start_daemon(
    config: Path,
    port: int,
    *extra: str,
    wait_s: float = 90.0,
    env_extra: dict[str, str] | None = None,
) -> Daemon:
    log = config.parent / "daemon.log"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    for k in ("NOTIFY_SOCKET", "WATCHDOG_USEC", "WATCHDOG_PID"):
        env.pop(k, None)
    env.update(env_extra or {})
    with log.open("wb") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "cli", "--config", str(config), "daemon", *extra],
            cwd=REPO,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    d = Daemon(proc, f"http://127.0.0.1:{port}", log, config=config, port=port)
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"daemon exited {proc.returncode}:\n{d.output()}")
        try:
            with d.client() as c:
                if c.get("/healthz").status_code in (200, 503):
                    return d
        except httpx.TransportError:
            pass
        time.sleep(0.2)
    d.stop()
    raise AssertionError(f"daemon not serving after {wait_s} s:\n{d.output()}")
