"""A real Prometheus (Debian's /usr/bin/prometheus) scrapes the daemon on the virtual cell with
the shipped alert rules; a camera nudge is injected and CalwatchDriftAlarm goes to firing."""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.conftest import REPO, require_service
from tests.monitor.daemonkit import TOKEN, commissioned_db, free_port, start_daemon, write_config

pytestmark = pytest.mark.slow

PROMETHEUS = shutil.which("prometheus") or "/usr/bin/prometheus"

SCRAPE = """
global:
  scrape_interval: 1s
  evaluation_interval: 1s
rule_files:
  - {rules}
scrape_configs:
  - job_name: calwatch
    scrape_interval: 1s
    authorization:
      type: Bearer
      credentials: {token}
    static_configs:
      - targets: ["127.0.0.1:{port}"]
"""


def wait_for(what: str, fn: Any, timeout_s: float, proc: subprocess.Popen[bytes]) -> Any:
    deadline = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < deadline:
        assert proc.poll() is None, f"prometheus exited {proc.returncode}"
        try:
            last = fn()
            if last:
                return last
        except httpx.TransportError as exc:
            last = exc
        time.sleep(0.5)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}; last: {last!r}")


@pytest.fixture
def prometheus_bin() -> str:
    require_service(Path(PROMETHEUS).is_file(), f"prometheus not installed at {PROMETHEUS}")
    return PROMETHEUS


def test_nudge_fires_the_drift_alarm(tmp_path: Path, prometheus_bin: str) -> None:
    url, cfg = commissioned_db(tmp_path)
    port = free_port()
    daemon = start_daemon(write_config(tmp_path, url, cfg, port), port, "--check-every", "2")
    prom_port = free_port()
    (tmp_path / "prometheus.yml").write_text(
        SCRAPE.format(rules=REPO / "deploy" / "prometheus" / "alerts.yml", token=TOKEN, port=port),
        encoding="utf-8",
    )
    prom_log = (tmp_path / "prometheus.log").open("wb")
    prom = subprocess.Popen(
        [
            prometheus_bin,
            f"--config.file={tmp_path / 'prometheus.yml'}",
            f"--storage.tsdb.path={tmp_path / 'tsdb'}",
            f"--web.listen-address=127.0.0.1:{prom_port}",
        ],
        stdout=prom_log,
        stderr=subprocess.STDOUT,
    )
    api = httpx.Client(base_url=f"http://127.0.0.1:{prom_port}", timeout=5.0)
    try:

        def up() -> bool:
            resp = api.get("/api/v1/query", params={"query": 'up{job="calwatch"}'})
            if resp.status_code != 200:  # 503 "Service Unavailable" until the TSDB is ready
                return False
            res = resp.json()["data"]["result"]
            return bool(res) and res[0]["value"][1] == "1"

        wait_for("the daemon scraped (up == 1)", up, 60, prom)

        def alerts() -> list[dict[str, Any]]:
            return list(api.get("/api/v1/alerts").json()["data"]["alerts"])

        assert not [a for a in alerts() if a["labels"]["alertname"] == "CalwatchDriftAlarm"]
        with daemon.client() as c:
            r = c.post(
                "/v1/sim/faults",
                json={"camera": cfg.serial, "kind": "nudge", "translation_mm": [5.0, 0.0, 0.0]},
            )
            assert r.status_code == 200, r.text
            check = c.post("/v1/checks", json={"camera": cfg.serial}).json()
        assert check["verdict"] == "alarm", check

        def firing() -> list[dict[str, Any]]:
            return [
                a
                for a in alerts()
                if a["labels"]["alertname"] == "CalwatchDriftAlarm" and a["state"] == "firing"
            ]

        (alert,) = wait_for("CalwatchDriftAlarm firing", firing, 60, prom)
        assert alert["labels"]["camera"] == cfg.serial
        assert alert["labels"]["severity"] == "critical"
        assert " mm" in alert["annotations"]["description"]
    finally:
        api.close()
        prom.terminate()
        prom.wait(20)
        prom_log.close()
        assert daemon.stop() == 0
