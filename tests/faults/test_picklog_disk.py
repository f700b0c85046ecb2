"""Fault: the disk under the pick log fills up (a real 1 MiB tmpfs). Holds: while the log
cannot write, every pick is answered 503 with Retry-After (never 202), /healthz says so, the
fiducial checks keep running and are stored; when space returns, picks are accepted and
written again."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
from sqlalchemy import func, select

from monitor.picklog import read_picks
from registry.db.monitor_tables import checks
from tests.faults.picklog_kit import ingest, record
from tests.monitor.picklog.test_disk import tmpfs


def test_disk_full_answers_503_retry_after_and_checks_keep_running(tmp_path: Path) -> None:
    with tmpfs(tmp_path / "small", "size=1m") as d:
        filler = d / "filler"
        filler.write_bytes(b"\0" * 800_000)
        with ingest(tmp_path, directory=d) as ing:
            w, h = ing.size_px
            rng = np.random.default_rng(5)
            noisy = rng.integers(0, 255, (h, w), dtype=np.uint8)  # ~300 kB as PNG
            frame = cv2.imencode(".png", noisy)[1].tobytes()
            acked_while_unwritable = 0
            statuses = []
            for i in range(40):
                unwritable = ing.metric("calwatch_pick_log_writable") == 0
                r = ing.post(record(i), frame)
                statuses.append(r.status_code)
                if unwritable:
                    acked_while_unwritable += r.status_code == 202
                    assert r.status_code == 503, r.text
                    assert r.headers["Retry-After"] == "1"
                    assert "cannot write" in r.json()["detail"]
                    assert "No space left on device" in r.json()["detail"]
                time.sleep(0.02)
            assert acked_while_unwritable == 0
            assert 503 in statuses, statuses
            health = ing.request("GET", "/healthz")
            assert health.status_code == 503 and health.json()["pick_log"]["ok"] is False
            with ing.kit.registry.engine.connect() as conn:
                before = conn.execute(select(func.count()).select_from(checks)).scalar_one()
            r = ing.request("POST", "/v1/checks", json={"camera": ing.kit.cfg.serial})
            assert r.status_code == 200, r.text  # the check runs and is stored
            with ing.kit.registry.engine.connect() as conn:
                after = conn.execute(select(func.count()).select_from(checks)).scalar_one()
            assert after == before + 1
            # space returns: the log writes again within a few retry intervals
            filler.unlink()
            deadline = time.monotonic() + 10
            while ing.metric("calwatch_pick_log_writable") == 0 and time.monotonic() < deadline:
                time.sleep(0.05)
            assert ing.metric("calwatch_pick_log_writable") == 1
            r = ing.post(record(100))
            assert r.status_code == 202, r.text
            assert ing.request("GET", "/healthz").json()["pick_log"]["ok"] is True
        written = [p.record.pick_id for f in sorted(d.glob("*.mcap")) for p in read_picks(f)]
        assert "f-0100" in written
