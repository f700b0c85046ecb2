"""Daemon resident memory under a steady pick load: 10 picks/s of 5 MP frames over HTTP.

    python -m tests.benchmarks.bench_daemon_memory [--minutes 10] [--rate 10]

Starts the real daemon (virtual 5 MP camera, pick log as JPEG so the encoder keeps up with
10 frames/s on two cores), posts picks at a fixed rate, and samples the daemon's VmRSS from
/proc every 30 s. Prints the samples, start vs end, and the drop counters; growth beyond noise
would show as a steady rise over the later samples.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import cv2

from monitor.check.capture import open_camera
from monitor.sim.scenarios import register_truth
from registry.store import Registry
from tests.benchmarks.bench_ingest import CONFIG, metric, record
from tests.benchmarks.bench_picklog import make_frames
from tests.monitor.cellkit import camera_config, migrated_sqlite
from tests.monitor.daemonkit import TOKEN, free_port, start_daemon


def rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=10.0)
    args = ap.parse_args()
    frames = make_frames(3)
    jpegs = [cv2.imencode(".jpg", f, [cv2.IMWRITE_JPEG_QUALITY, 90])[1].tobytes() for f in frames]
    cfg = camera_config(source="sim:demo-5mp")
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        url = migrated_sqlite(tmp / "b.db")
        cam = open_camera(cfg.source, time.time_ns, serial=cfg.serial, fiducial=cfg.fiducial)
        assert cam.cell is not None
        with Registry.open(url) as reg:
            register_truth(reg, cam.cell, cfg.lens)
        port = free_port()
        conf = tmp / "calwatch.toml"
        text = CONFIG.format(
            url=url,
            serial=cfg.serial,
            lens=cfg.lens,
            fiducial=cfg.fiducial,
            port=port,
            token=TOKEN,
            picks=tmp / "picks",
        )
        conf.write_text(text + 'frame_format = "jpeg"\nretention_max_total_bytes = 2000000000\n')
        d = start_daemon(conf, port)
        samples: list[tuple[float, float]] = []
        try:
            with d.client() as c:
                t0 = time.monotonic()
                period = 1.0 / args.rate
                i = 0
                next_sample = 0.0
                while (now := time.monotonic() - t0) < args.minutes * 60:
                    if now >= next_sample:
                        samples.append((now, rss_mib(d.proc.pid)))
                        print(
                            f"t={now:6.0f} s  RSS {samples[-1][1]:7.1f} MiB  picks {i}", flush=True
                        )
                        next_sample += 30.0
                    files = {
                        "record": (None, json.dumps(record(i, cfg.serial)), "application/json"),
                        "frame": ("f.jpg", jpegs[i % 3], "image/jpeg"),
                    }
                    r = c.post("/v1/picks", files=files)
                    assert r.status_code == 202, r.text
                    i += 1
                    time.sleep(max(0.0, t0 + i * period - time.monotonic()))
                samples.append((time.monotonic() - t0, rss_mib(d.proc.pid)))
                logged = metric(c, "calwatch_picks_logged_total")
                dropped = metric(c, "calwatch_pick_frames_dropped_total")
        finally:
            code = d.stop(120)
        assert code == 0, d.output()
    first = samples[1][1] if len(samples) > 2 else samples[0][1]  # after warm-up
    print(
        f"{i} picks posted in {samples[-1][0]:.0f} s ({i / samples[-1][0]:.2f}/s); logged "
        f"{logged:.0f}, frames dropped {dropped:.0f}"
    )
    print(
        f"RSS start {samples[0][1]:.1f} MiB, after 30 s {first:.1f} MiB, end "
        f"{samples[-1][1]:.1f} MiB (end/30 s = {samples[-1][1] / first:.3f})"
    )


if __name__ == "__main__":
    main()
