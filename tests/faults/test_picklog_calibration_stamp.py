"""Fault: picks captured before their file is opened (the usual case: capture, queue, then
write), out of order, and across a calibration change. Holds: read as Foxglove reads it (each
image with its camera's latest ``CameraCalibration`` at or before the image's log time), every
image of every file has a calibration, in calwatch's Python reader and in @mcap/core's."""

from __future__ import annotations

import bisect
import threading
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader
from prometheus_client import CollectorRegistry

from monitor.picklog import PickLogger
from monitor.picklog.schemas import Topics
from tests.monitor.picklog import synth

S = 1_000_000_000


def uncalibrated_images(times: dict[str, list[int]], serial: str = "cam0") -> list[int]:
    """Log times of the images that have no calibration at or before them (Foxglove's rule)."""
    cals = sorted(times.get(Topics.calibration(serial), []))
    return [t for t in times.get(Topics.image(serial), []) if bisect.bisect_right(cals, t) == 0]


def python_times(path: Path) -> dict[str, list[int]]:
    out: dict[str, list[int]] = {}
    with open(path, "rb") as f:
        for _s, channel, msg in make_reader(f).iter_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append(msg.log_time)
    return out


def test_every_image_has_a_calibration_at_or_before_it(tmp_path: Path, node_reader: Any) -> None:
    """Picks captured 5 s before the writer's clock, one captured earlier than the file's first
    pick, and a calibration change (a new file) whose first picks predate it."""
    rng = np.random.default_rng(8)
    clock = {"t": synth.T0_NS + 5 * S}
    written = threading.Semaphore(0)
    with PickLogger(
        tmp_path,
        [synth.calibration()],
        registry=CollectorRegistry(),
        max_frame_wait_s=None,
        clock=lambda: clock["t"],
        index_sink=lambda _: written.release(),
    ) as lg:
        order = [3, 4, 0, 5]  # pick 0 captured before the file's first pick (3)
        for i in order:
            lg.log(synth.pick(i, rng))
            assert written.acquire(timeout=10)
        lg.set_calibrations([synth.calibration()])  # a new file for what follows
        clock["t"] += 10 * S
        for i in (100, 101):  # captured before the new file is opened
            lg.log(synth.pick(i, rng, t0_ns=synth.T0_NS + 4 * S))
            assert written.acquire(timeout=10)
    files = sorted(tmp_path.glob("*.mcap"))
    assert len(files) == 2
    for f in files:
        py = python_times(f)
        assert len(py[Topics.image("cam0")]) in (2, 4)
        assert uncalibrated_images(py) == [], (f.name, py[Topics.calibration("cam0")])
        js = node_reader("indexed", f)
        assert js["returncode"] == 0, js
        js_times = {k: [int(t) for t in v] for k, v in js["log_times"].items()}
        assert sorted(js_times[Topics.image("cam0")]) == sorted(py[Topics.image("cam0")])
        assert uncalibrated_images(js_times) == []
