"""Benchmark: one fiducial check of N = 5 frames of 5 MP (2448x2048), end to end.

Run: ``python -m tests.benchmarks.bench_check``. The frames are rendered by the virtual cell
(``sim:demo-5mp``, 100 mm marker) before timing and replayed, so the timed check is grab +
detection + pose + combination + verdict + SQLite write + metrics, as in the daemon. Baseline
measured in the same run: one ``cv2.cvtColor`` (BGR -> grey) plus one full-frame
``ArucoDetector.detectMarkers`` of one frame. Target: one check <= 1 s.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from prometheus_client import CollectorRegistry

from monitor.check.capture import CameraHandle
from monitor.check.checks import CheckRunner
from monitor.check.commission import commission
from monitor.check.metrics import MonitorMetrics
from monitor.check.sources import Frame
from monitor.check.store import Trigger
from monitor.config import CameraConfig
from monitor.sim.cell import ManualClock
from monitor.sim.scenarios import make_scenario, register_truth
from registry.core.fiducial import make_marker_detector
from registry.db.engine import make_engine
from registry.db.migrate import upgrade
from registry.store import Registry

N = 5
REPEATS = 5


class Replay:
    """Pre-rendered frames as a FrameSource."""

    def __init__(self, images: list[NDArray[np.uint8]], clock: ManualClock) -> None:
        self.images = images
        self.clock = clock
        self.i = 0

    @property
    def name(self) -> str:
        return "replay"

    def grab(self) -> Frame:
        img = self.images[self.i % len(self.images)]
        self.i += 1
        return Frame(img, self.clock(), self.name)


def main() -> None:
    clock = ManualClock(1_796_000_000_000_000_000)
    cfg = CameraConfig(
        serial="BENCH-5MP",
        lens="kowa-lm8hc-f4-focus500",
        source="sim:demo-5mp",
        fiducial="aruco:DICT_5X5_250:7:0.1",
    )
    cell = make_scenario("demo-5mp", serial=cfg.serial, fiducial=cfg.fiducial, clock=clock)
    t = time.perf_counter()
    ref_frames = [cell.render(clock()) for _ in range(N)]
    check_frames = [cell.render(clock()) for _ in range(N)]
    print(
        f"rendered {2 * N} frames {check_frames[0].shape[::-1]} in {time.perf_counter() - t:.1f} s"
    )

    with tempfile.TemporaryDirectory() as tmp:
        url = f"sqlite:///{Path(tmp) / 'bench.db'}"
        engine = make_engine(url)
        upgrade(engine)
        engine.dispose()
        with Registry.open(url, clock=clock) as reg:
            register_truth(reg, cell, cfg.lens)
            commission(cfg, CameraHandle(Replay(ref_frames, clock)), reg, clock(), frames=N)
            metrics = MonitorMetrics(CollectorRegistry(), version="b", opencv="5", python="3")
            metrics.configure_camera(cfg.serial, interval_s=3600, thresholds=cfg.thresholds())
            runner = CheckRunner(
                cfg, CameraHandle(Replay(check_frames, clock)), reg, clock, metrics
            )
            times = []
            verdict = ""
            for _ in range(REPEATS):
                t0 = time.perf_counter()
                res = runner.run(Trigger.MANUAL)
                times.append(time.perf_counter() - t0)
                verdict = res.record.verdict.value

    bgr = cv2.cvtColor(check_frames[0], cv2.COLOR_GRAY2BGR)
    detector = make_marker_detector("DICT_5X5_250")
    base = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
        detector.detectMarkers(grey)
        base.append(time.perf_counter() - t0)

    check_s = statistics.median(times)
    base_s = statistics.median(base)
    print(f"baseline (cvtColor + full-frame detectMarkers, 1 frame): {base_s * 1000:.0f} ms")
    print(
        f"one check, N={N} frames of 5 MP (verdict {verdict}): median {check_s * 1000:.0f} ms, "
        f"min {min(times) * 1000:.0f} ms, max {max(times) * 1000:.0f} ms"
    )
    print(
        f"ratio check / baseline: {check_s / base_s:.2f}x; target <= 1 s: "
        f"{'met' if check_s <= 1.0 else 'MISSED'}"
    )


if __name__ == "__main__":
    main()
