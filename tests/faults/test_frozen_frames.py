"""A frozen camera: frames of one check that repeat one another exactly.

Issue 12 follow-up: a ``files:`` source with one image (or a driver that returns its last
buffer) read as ``ok`` with a 0.39 mm noise floor where the real one is about 0.8 mm, because
the check's noise is the scatter between its frames. What must hold: any frame equal pixel for
pixel to an earlier one of the same check fails the check (reason ``frozen-frames``), stored and
counted like every other failure; real, simulated and capture-tool frames (new noise per
exposure) still pass.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
from prometheus_client import CollectorRegistry

from monitor.check.capture import CameraHandle, open_camera
from monitor.check.checks import CheckResult, CheckRunner
from monitor.check.frozen_frames import repeated_frames
from monitor.check.metrics import MonitorMetrics
from monitor.check.sources import Frame, ImageFilesSource
from monitor.check.store import Trigger, last_check
from registry.core.drift import FailureReason, Verdict
from tests.cli.helpers import calwatch
from tests.cli.test_monitor_cli import setup_cell
from tests.monitor.cellkit import FIDUCIAL, Kit, make_kit


@pytest.fixture(scope="module")
def kit(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Kit]:
    k = make_kit(tmp_path_factory.mktemp("frozen"), frames=8)
    yield k
    k.registry.close()


class LastBufferDriver:
    """A driver that delivers ``fresh`` new exposures, then keeps handing back the last one."""

    name = "vendor:stuck"

    def __init__(self, kit: Kit, fresh: int) -> None:
        assert kit.camera.cell is not None
        self._cell = kit.camera.cell
        self._fresh = fresh
        self._last: Frame | None = None

    def grab(self) -> Frame:
        if self._last is None or self._fresh > 0:
            self._fresh -= 1
            self._last = self._cell.grab()
        return self._last


def run_check(kit: Kit, frames: CameraHandle) -> tuple[CheckResult, CollectorRegistry]:
    reg = CollectorRegistry()
    metrics = MonitorMetrics(reg, version="t", opencv="5", python="3")
    metrics.configure_camera(kit.cfg.serial, interval_s=3600, thresholds=kit.cfg.thresholds())
    kit.clock.advance(60)
    r = CheckRunner(kit.cfg, frames, kit.registry, kit.clock, metrics)
    return r.run(Trigger.MANUAL, frames=5), reg


def files_camera(kit: Kit, directory: Path, images: int) -> CameraHandle:
    assert kit.camera.cell is not None
    directory.mkdir()
    for i in range(images):
        cv2.imwrite(str(directory / f"f{i}.png"), kit.camera.cell.grab().image)
    src = ImageFilesSource(f"{directory}/*.png", kit.clock)
    return CameraHandle(src, robot=kit.camera.robot)


def assert_frozen(kit: Kit, res: CheckResult, reg: CollectorRegistry, repeated: int) -> None:
    assert (res.record.verdict, res.record.reason) == (Verdict.FAILED, FailureReason.FROZEN_FRAMES)
    assert res.outcome.floor is None and res.record.noise_translation_m is None
    assert f"{repeated} of 5 frames are exact repeats" in str(res.record.detail["message"])
    stored = last_check(kit.registry.engine, kit.cfg.serial)
    assert stored is not None and stored.id == res.record.id
    assert (stored.verdict, stored.reason) == (Verdict.FAILED, FailureReason.FROZEN_FRAMES)
    cam = kit.cfg.serial
    labels = {"camera": cam, "reason": "frozen-frames"}
    assert reg.get_sample_value("calwatch_check_failures_total", labels) == 1
    assert reg.get_sample_value("calwatch_checks_total", {"camera": cam, "result": "failed"}) == 1


def test_a_files_source_with_one_image_fails_frozen(kit: Kit, tmp_path: Path) -> None:
    """Fault: ``files:<glob>`` matching one image, a 5-frame check (was ``ok``, noise floor
    0.39 mm). Must hold: ``failed`` / ``frozen-frames`` naming 4 repeats of 5, no noise floor,
    stored and counted in ``calwatch_check_failures_total{reason="frozen-frames"}``."""
    res, reg = run_check(kit, files_camera(kit, tmp_path / "one", 1))
    assert_frozen(kit, res, reg, 4)


def test_a_driver_returning_its_last_buffer_fails_frozen(kit: Kit) -> None:
    """Fault: a driver that gives 3 new exposures and then its last buffer twice more. Must
    hold: ``failed`` / ``frozen-frames`` (2 repeats of 5): even partial repeats bias the noise
    estimate low, so they are not averaged in."""
    res, reg = run_check(kit, CameraHandle(LastBufferDriver(kit, 3), robot=kit.camera.robot))
    assert_frozen(kit, res, reg, 2)


def test_distinct_exposures_pass(kit: Kit, tmp_path: Path) -> None:
    """Not a fault: the virtual cell itself, and a ``files:`` source with one new exposure per
    grab (5 files for 5 frames, as a capture tool writes them). Must hold: ``ok`` with a noise
    floor (the virtual cell renders new sensor noise into every frame)."""
    assert kit.camera.cell is not None
    frames = [kit.camera.cell.grab().image for _ in range(5)]
    assert repeated_frames(frames) == 0
    for camera in (kit.camera, files_camera(kit, tmp_path / "five", 5)):
        res, _ = run_check(kit, camera)
        assert res.record.verdict is Verdict.OK, res.outcome.detail
        assert res.record.noise_translation_m is not None and res.record.frames_used == 5


def test_the_rule_is_exact_equality() -> None:
    """Fault: frames that are almost the same. Must hold: a frame differing from an earlier
    one in a single pixel by 1 DN is a new exposure; the same pixels in another shape or dtype
    are not a repeat; an exact copy (a new array) is."""
    rng = np.random.default_rng(3)
    a = rng.integers(0, 256, (40, 60), dtype=np.uint8)
    b = a.copy()
    b[17, 23] ^= 1
    assert repeated_frames([a, b]) == 0
    assert repeated_frames([a, a.reshape(60, 40), a.view(np.int8)]) == 0  # type: ignore[list-item]
    assert repeated_frames([a, b, a.copy(), b.copy(), a]) == 3


def test_commissioning_on_frozen_frames_registers_nothing(tmp_path: Path) -> None:
    """Fault: ``calwatch monitor commission`` through a ``files:`` source with one image (the
    reference's noise, and so every later check's floor, would come out too small). Must hold:
    exit 1 naming the repeated frames, and no fiducial reference registered."""
    cfg, _ = setup_cell(tmp_path)
    cam = open_camera("sim:demo", time.time_ns, serial="SIM-DEMO", fiducial=FIDUCIAL)
    assert cam.cell is not None
    (tmp_path / "one").mkdir()
    cv2.imwrite(str(tmp_path / "one" / "f0.png"), cam.cell.grab().image)
    frozen = tmp_path / "frozen.toml"
    text = cfg.read_text(encoding="utf-8")
    frozen.write_text(text.replace('source = "sim:demo"', f'source = "files:{tmp_path}/one/*.png"'))
    r = calwatch("--config", str(frozen), "monitor", "commission", "--camera", "SIM-DEMO")
    assert r.code == 1, (r.code, r.err)
    assert "19 of 20 frames are exact repeats of an earlier frame" in r.err, r.err
    r = calwatch("--config", str(cfg), "monitor", "check", "--camera", "SIM-DEMO", "--json")
    assert json.loads(r.out)["verdict"] == "uncommissioned", r.out  # no reference was stored
