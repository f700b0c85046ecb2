"""Pick ingest over HTTP (``POST /v1/picks`` to the daemon) vs in-process (``PickLogger.log``),
5 MP frames, same settings, same frames, same run.

    python -m tests.benchmarks.bench_ingest [--picks N]

In-process: the caller's ``log()`` latency, and throughput = N picks / time until ``close()``
has written them all. HTTP: one client posting in sequence (the PNG bytes are encoded once
beforehand: the vision app's encoder is not the daemon's cost); latency = request round trip
until the 202, throughput = N / time until ``calwatch_picks_logged_total`` reaches N, then the
daemon is stopped (SIGTERM) and the file read back. Both are bound by the PNG encoder pool
(2 cores shared with the client here). Over load the logger drops frames (overload: more than
``max_queued_frames`` pending; late: not encoded ``max_frame_wait_s`` after ``log()``) and keeps
the metadata, so both picks/s and frames stored/s are reported.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import httpx
import numpy as np
from prometheus_client import CollectorRegistry, generate_latest
from prometheus_client.parser import text_string_to_metric_families

from monitor.check.calibration import load_snapshot
from monitor.check.capture import open_camera
from monitor.config import PickLogSettings
from monitor.daemon.pick_service import pick_calibration
from monitor.picklog import PickLogger, read_picks
from monitor.picklog.record import Pick
from monitor.sim.scenarios import register_truth
from registry.core.frames import FramedTransform
from registry.store import Registry
from tests.benchmarks.bench_picklog import make_frames
from tests.monitor.cellkit import camera_config, migrated_sqlite
from tests.monitor.daemonkit import TOKEN, free_port, start_daemon

CONFIG = """
[registry]
db_url = "{url}"

[[monitor.cameras]]
serial = "{serial}"
lens = "{lens}"
source = "sim:demo-5mp"
fiducial = "{fiducial}"

[daemon]
port = {port}
token = "{token}"
max_request_bytes = 67108864

[picklog]
directory = "{picks}"
"""


def record(i: int, serial: str) -> dict[str, object]:
    T = FramedTransform.from_R_t("cam", "obj", np.eye(3), [0.01 * (i % 7), 0.0, 0.8])
    return {
        "pick_id": f"bench-{i:05d}",
        "time_ns": time.time_ns(),
        "camera": serial,
        "T_cam_obj": T.matrix.reshape(-1).tolist(),
        "uv_px": [[100.0 + i % 50, 200.0], [300.0, 400.0], [500.0, 600.0], [700.0, 800.0]],
        "inliers": 4,
        "reprojection_rms_px": 0.3,
        "outcome": "success",
    }


def pick_of(rec: dict[str, object], frame: np.ndarray) -> Pick:
    T = np.array(rec["T_cam_obj"], dtype=np.float64).reshape(4, 4)
    return Pick(
        str(rec["pick_id"]),
        int(str(rec["time_ns"])),
        str(rec["camera"]),
        FramedTransform("cam", "obj", T),
        frame=frame,
        uv_px=np.array(rec["uv_px"], dtype=np.float64),
        inliers=4,
        reprojection_rms_px=0.3,
    )


def pct(xs: list[float], q: float) -> float:
    return float(np.percentile(np.array(xs), q))


def metric(client: httpx.Client, name: str) -> float:
    total = 0.0
    for fam in text_string_to_metric_families(client.get("/metrics").text):
        for s in fam.samples:
            if s.name == name:
                total += s.value
    return total


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--picks", type=int, default=20)
    n = ap.parse_args().picks
    frames = make_frames(3)
    pngs = [cv2.imencode(".png", f)[1].tobytes() for f in frames]
    h, w = frames[0].shape
    print(f"{n} picks of {w}x{h} grey, PNG ~{len(pngs[0]) >> 20} MiB each")
    cfg = camera_config(source="sim:demo-5mp")
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        url = migrated_sqlite(tmp / "b.db")
        cam = open_camera(cfg.source, time.time_ns, serial=cfg.serial, fiducial=cfg.fiducial)
        assert cam.cell is not None
        with Registry.open(url) as reg:
            register_truth(reg, cam.cell, cfg.lens)
            cal = pick_calibration(load_snapshot(reg, cfg.serial, cfg.lens, 0))
        assert cal is not None
        settings = PickLogSettings()

        # -- in-process -----------------------------------------------------------------------
        lat_in: list[float] = []
        t0 = time.perf_counter()
        metrics = CollectorRegistry()
        with PickLogger(
            tmp / "inproc",
            [cal],
            registry=metrics,
            max_frame_wait_s=settings.max_frame_wait_s,
            fsync_interval_s=settings.fsync_interval_s,
        ) as logger:
            for i in range(n):
                p = pick_of(record(i, cfg.serial), frames[i % 3].copy())
                t = time.perf_counter()
                logger.log(p)
                lat_in.append(time.perf_counter() - t)
        t_in = time.perf_counter() - t0
        late_in = sum(
            sample.value
            for fam in text_string_to_metric_families(generate_latest(metrics).decode())
            for sample in fam.samples
            if sample.name == "calwatch_pick_frames_dropped_total"
        )

        # -- over HTTP ------------------------------------------------------------------------
        port = free_port()
        conf = tmp / "calwatch.toml"
        conf.write_text(
            CONFIG.format(
                url=url,
                serial=cfg.serial,
                lens=cfg.lens,
                fiducial=cfg.fiducial,
                port=port,
                token=TOKEN,
                picks=tmp / "http",
            )
        )
        d = start_daemon(conf, port)
        lat_http: list[float] = []
        try:
            with d.client() as c:
                t0 = time.perf_counter()
                for i in range(n):
                    files = {
                        "record": (None, json.dumps(record(i, cfg.serial)), "application/json"),
                        "frame": ("f.png", pngs[i % 3], "image/png"),
                    }
                    t = time.perf_counter()
                    r = c.post("/v1/picks", files=files)
                    lat_http.append(time.perf_counter() - t)
                    assert r.status_code == 202, r.text
                while metric(c, "calwatch_picks_logged_total") < n:
                    time.sleep(0.01)
                t_http = time.perf_counter() - t0
                late_http = metric(c, "calwatch_pick_frames_dropped_total")
        finally:
            code = d.stop(120)
        assert code == 0, d.output()
        stored = [p for f in sorted((tmp / "http").glob("*.mcap")) for p in read_picks(f)]
        assert len(stored) == n and all(p.complete for p in stored)

    med_in, med_http = statistics.median(lat_in), statistics.median(lat_http)
    print(
        f"in-process: log() median {med_in * 1e3:.2f} ms p99 {pct(lat_in, 99) * 1e3:.2f} ms; "
        f"{n / t_in:.2f} picks/s; frames dropped {late_in:.0f}, "
        f"{(n - late_in) / t_in:.2f} frames stored/s"
    )
    print(
        f"HTTP:       202 median {med_http * 1e3:.1f} ms p99 {pct(lat_http, 99) * 1e3:.1f} ms; "
        f"{n / t_http:.2f} picks/s; frames dropped {late_http:.0f}, "
        f"{(n - late_http) / t_http:.2f} frames stored/s"
    )
    print(
        f"ratio HTTP/in-process: latency x{med_http / med_in:.0f}, "
        f"picks/s x{(n / t_http) / (n / t_in):.2f}, "
        f"frames stored/s x{((n - late_http) / t_http) / max((n - late_in) / t_in, 1e-9):.2f}"
    )


if __name__ == "__main__":
    main()
