"""The daemon as a subprocess on the virtual cell: health, metrics, API, auth, limits, SIGTERM;
and its start-up refusals."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from prometheus_client.parser import text_string_to_metric_families

from monitor.check.store import Trigger, last_success_ns, list_checks
from registry.db.engine import make_engine
from tests.cli.helpers import calwatch
from tests.conftest import REPO
from tests.monitor.cellkit import camera_config, migrated_sqlite
from tests.monitor.daemonkit import (
    TOKEN,
    Daemon,
    NotifySocket,
    commissioned_db,
    free_port,
    start_daemon,
    write_config,
)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def notify(tmp_path_factory: pytest.TempPathFactory) -> Iterator[NotifySocket]:
    n = NotifySocket(tmp_path_factory.mktemp("sd") / "notify.sock")
    yield n
    n.close()


@pytest.fixture(scope="module")
def daemon(tmp_path_factory: pytest.TempPathFactory, notify: NotifySocket) -> Iterator[Daemon]:
    tmp = tmp_path_factory.mktemp("daemon")
    url, cfg = commissioned_db(tmp)
    port = free_port()
    env = {"NOTIFY_SOCKET": str(notify.path), "WATCHDOG_USEC": "1000000"}
    d = start_daemon(write_config(tmp, url, cfg, port), port, "--check-every", "3", env_extra=env)
    d.db_url = url
    yield d
    d.stop()


def metrics(d: Daemon) -> dict[tuple[str, tuple[tuple[str, str], ...]], float]:
    with d.client() as c:
        r = c.get("/metrics")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain")
    out = {}
    for fam in text_string_to_metric_families(r.text):
        for s in fam.samples:
            out[(s.name, tuple(sorted(s.labels.items())))] = s.value
    return out


def test_healthz(daemon: Daemon) -> None:
    with daemon.client() as c:
        r = c.get("/healthz")
    assert r.status_code == 200, r.text
    h = r.json()
    assert h["status"] == "ok" and h["database"]["ok"] and h["scheduler"]["running"]
    (cam,) = h["cameras"]
    assert cam["serial"] == "SIM-DEMO" and cam["commissioned"] and cam["calibration_loaded"]


def test_metrics_exposition(daemon: Daemon) -> None:
    m = metrics(daemon)
    assert m[("calwatch_registry_database_up", ())] == 1.0
    cam = (("camera", "SIM-DEMO"),)
    assert m[("calwatch_check_interval_seconds", cam)] == 3.0
    assert m[("calwatch_drift_threshold_meters", (*cam, ("level", "alarm")))] == 0.002
    assert 0 < m[("calwatch_drift_noise_floor_meters", cam)] < 0.002
    kinds = {dict(k[1]).get("kind") for k in m if k[0] == "calwatch_calibration_info"}
    assert kinds == {"intrinsics", "hand-eye", "fiducial-reference"}


def test_post_check_runs_and_is_stored(daemon: Daemon) -> None:
    with daemon.client() as c:
        r = c.post("/v1/checks", json={"camera": "SIM-DEMO", "frames": 3})
        assert r.status_code == 200, r.text
        rec = r.json()
        assert (rec["verdict"], rec["trigger"], rec["frames_used"]) == ("ok", "api", 3)
        assert rec["id"] is not None and rec["reference_version"] == 1
        active = c.get("/v1/calibrations/active").json()
    assert active["source"] == "database"
    assert active["cameras"][0]["hand_eye"]["parent"] == "base"
    assert (
        metrics(daemon)[("calwatch_checks_total", (("camera", "SIM-DEMO"), ("result", "ok")))] >= 1
    )


@pytest.mark.parametrize("token", [None, "wrong", TOKEN + "x"])
def test_wrong_or_missing_token_is_401(daemon: Daemon, token: str | None) -> None:
    with daemon.client(token) as c:
        for method, path in [("GET", "/healthz"), ("GET", "/metrics"), ("POST", "/v1/checks")]:
            r = c.request(method, path, json={"camera": "SIM-DEMO"})
            assert r.status_code == 401, (path, r.text)
            assert r.headers["www-authenticate"] == "Bearer"


def api_checks(d: Daemon) -> int:
    engine = make_engine(d.db_url)
    try:
        return sum(r.trigger is Trigger.API for r in list_checks(engine, "SIM-DEMO", 10000))
    finally:
        engine.dispose()


def test_bad_requests(daemon: Daemon) -> None:
    before = api_checks(daemon)
    with daemon.client() as c:
        assert c.post("/v1/checks", json={"camera": "NOPE"}).status_code == 404
        assert c.post("/v1/checks", json={"cam": "SIM-DEMO"}).status_code == 422
        assert c.post("/v1/checks", json={"camera": "SIM-DEMO", "frames": 0}).status_code == 422
        assert (
            c.post(
                "/v1/checks", content=b"{not json", headers={"content-type": "application/json"}
            ).status_code
            == 422
        )
        big = json.dumps({"camera": "SIM-DEMO", "pad": "x" * 100_000})
        r = c.post("/v1/checks", content=big, headers={"content-type": "application/json"})
        assert r.status_code == 413

        def chunks() -> Iterator[bytes]:  # no content-length: counted as it streams
            for _ in range(20):
                yield b"x" * 8192

        r = c.post("/v1/checks", content=chunks(), headers={"content-type": "application/json"})
        assert r.status_code == 413
        assert c.post("/v1/sim/faults", json={"camera": "NOPE", "kind": "nudge"}).status_code == 404
    with daemon.client("wrong") as c:
        assert c.post("/v1/checks", json={"camera": "SIM-DEMO"}).status_code == 401
    assert api_checks(daemon) == before  # none of them ran (or stored) a check


def test_systemd_ready_and_watchdog(daemon: Daemon, notify: NotifySocket) -> None:
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and not any("WATCHDOG=1" in m for m in notify.messages):
        time.sleep(0.1)
    ready = [m for m in notify.messages if "READY=1" in m]
    assert len(ready) == 1 and "STATUS=1 camera(s), db ok; SIM-DEMO: commissioned" in ready[0]
    assert any(m == "WATCHDOG=1" for m in notify.messages)


def test_sigterm_exits_zero(daemon: Daemon, notify: NotifySocket) -> None:
    assert daemon.stop() == 0
    time.sleep(0.3)  # the last datagram is read by the socket's thread
    assert any("STOPPING=1" in m for m in notify.messages)
    out = daemon.output()
    assert "calwatch daemon stopped" in out
    assert "Traceback" not in out


def test_restart_restores_last_success_from_the_database(daemon: Daemon) -> None:
    """After the SIGTERM above: a new daemon exports the last successful check of the DB (no
    false overdue alert), before it has run a check of its own."""
    assert daemon.proc.poll() is not None and daemon.config is not None
    engine = make_engine(daemon.db_url)
    try:
        last_ok = last_success_ns(engine, "SIM-DEMO")
    finally:
        engine.dispose()
    assert last_ok is not None
    again = start_daemon(daemon.config, daemon.port)  # shifts only: no check runs right away
    try:
        m = metrics(again)
        key = ("calwatch_last_successful_check_timestamp_seconds", (("camera", "SIM-DEMO"),))
        assert m[key] == pytest.approx(last_ok / 1e9)
        assert m[("calwatch_checks_total", (("camera", "SIM-DEMO"), ("result", "ok")))] == 0.0
        assert m[("calwatch_check_verdict", (("camera", "SIM-DEMO"), ("verdict", "ok")))] == 1.0
    finally:
        assert again.stop() == 0


def test_start_up_refusals(tmp_path: Path) -> None:
    empty = f"sqlite:///{tmp_path}/empty.db"
    url = migrated_sqlite(tmp_path / "ok.db")
    cfg = camera_config()
    path = write_config(tmp_path, empty, cfg, free_port())
    r = calwatch("--config", str(path), "daemon")
    assert r.code == 1 and "not migrated" in r.err and "calwatch db upgrade" in r.err, r.err
    text = write_config(tmp_path, url, cfg, free_port(), token="").read_text()
    path.write_text(
        text.replace('host = "127.0.0.1"', 'host = "0.0.0.0"').replace('token = ""\n', "")
    )
    r = calwatch("--config", str(path), "daemon")
    assert r.code == 1 and "is not loopback: set [daemon] token" in r.err, r.err
    pg = "postgresql+psycopg://nobody@127.0.0.1:1/none"
    path.write_text(write_config(tmp_path, pg, cfg, free_port()).read_text())
    r = calwatch("--config", str(path), "daemon")
    assert r.code == 1 and "unreachable at start-up" in r.err and r.err.count("\n") == 1, r.err


def test_port_in_use_is_a_one_line_error(tmp_path: Path) -> None:
    url = migrated_sqlite(tmp_path / "ok.db")
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        path = write_config(tmp_path, url, camera_config(), port)
        r = subprocess.run(
            [sys.executable, "-m", "cli", "--config", str(path), "daemon"],
            cwd=REPO,
            env={**os.environ, "PYTHONPATH": str(REPO)},
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
    assert r.returncode == 1, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith(f"calwatch: error: cannot listen on 127.0.0.1:{port}"), r.stderr
