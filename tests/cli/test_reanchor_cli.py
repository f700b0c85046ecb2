"""``calwatch monitor reanchor`` end to end: the virtual cell's 1280x960 camera (``sim:demo-1280``,
the demo's 240 mm board at 0.6 m) commissioned, then frames of it written to files as a capture
tool would, and ``monitor check`` + ``monitor reanchor`` run on them. A focal length +1 % (the
registered K unchanged) is refused with exit 11 and nothing registered; the same scene at focal
x1.000 with a 2 mm / 0.5 deg nudge is re-anchored."""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from monitor.check.capture import open_camera
from monitor.check.commission import commission
from monitor.check.reanchor import hand_eye_key
from monitor.sim.cell import Fault, FaultKind, ManualClock, VirtualCell
from monitor.sim.scenarios import register_truth
from registry.store import Registry
from tests.cli.helpers import calwatch
from tests.monitor.cellkit import camera_config, migrated_sqlite
from tests.monitor.reanchorkit import BOARD, random_nudge

pytestmark = pytest.mark.slow  # ~10 s per test and ~9 s to commission, on the shared machine

SERIAL = "SIM-1280"
LENS = "kowa-lm6hc-f4-focus600"
HOUR_NS = 3_600_000_000_000
THRESHOLDS = {"warn_mm": 0.5, "alarm_mm": 1.0, "warn_deg": 0.1, "alarm_deg": 0.2}
CONFIG = """
[registry]
db_url = "{url}"

[[monitor.cameras]]
serial = "{serial}"
lens = "{lens}"
source = "{source}"
fiducial = "{fiducial}"
warn_mm = {warn_mm}
alarm_mm = {alarm_mm}
warn_deg = {warn_deg}
alarm_deg = {alarm_deg}
"""


@dataclass
class Commissioned:
    db: Path
    cell: VirtualCell
    clock: ManualClock


@pytest.fixture(scope="module")
def commissioned(tmp_path_factory: pytest.TempPathFactory) -> Commissioned:
    """The cell with its true calibration registered and commissioned (3 frames) an hour ago."""
    db = tmp_path_factory.mktemp("reanchor") / "calwatch.db"
    url = migrated_sqlite(db)
    clock = ManualClock(time.time_ns() - HOUR_NS)
    cam = open_camera("sim:demo-1280", clock, serial=SERIAL, fiducial=BOARD)
    assert cam.cell is not None
    cfg = camera_config(
        serial=SERIAL, lens=LENS, source="sim:demo-1280", fiducial=BOARD, **THRESHOLDS
    )
    with Registry.open(url, clock=clock) as reg:
        register_truth(reg, cam.cell, LENS)
        commission(cfg, cam, reg, clock(), frames=3)
    return Commissioned(db, cam.cell, clock)


def _setup(tmp: Path, c: Commissioned, faults: Sequence[Fault]) -> tuple[Path, str]:
    """A copy of the commissioned registry and a config whose camera replays 2 frames of the
    cell with ``faults``, rendered now."""
    db = tmp / "calwatch.db"
    shutil.copy(c.db, db)
    c.clock.advance(60)
    c.cell.faults[:] = faults
    frames = tmp / "frames"
    frames.mkdir()
    for k in range(2):
        assert cv2.imwrite(str(frames / f"{k}.png"), c.cell.render(c.clock()))
    url = f"sqlite:///{db}"
    cfg = tmp / "calwatch.toml"
    cfg.write_text(
        CONFIG.format(
            url=url,
            serial=SERIAL,
            lens=LENS,
            source=f"files:{frames}/*.png",
            fiducial=BOARD,
            **THRESHOLDS,
        ),
        encoding="utf-8",
    )
    return cfg, url


def _check_then_reanchor(cfg: Path) -> tuple[int, str, str]:
    r = calwatch("--config", str(cfg), "monitor", "check", "--camera", SERIAL, "--frames", "2")
    assert r.code == 11, r.out + r.err  # alarm: a confirmed drift to re-anchor
    r = calwatch(
        "--config", str(cfg), "monitor", "reanchor", "--camera", SERIAL, "--frames", "2", "--json"
    )
    return r.code, r.out, r.err


def _hand_eye_versions(url: str) -> int:
    with Registry.open(url) as reg:
        return len(reg.versions(hand_eye_key(camera_config(serial=SERIAL, lens=LENS))))


def test_a_focal_length_one_percent_longer_is_refused(
    tmp_path: Path, commissioned: Commissioned
) -> None:
    t = commissioned.clock() + 60_000_000_000  # the frames' time (_setup advances 60 s)
    refocus = Fault(FaultKind.THERMAL_DRIFT, t - HOUR_NS, None, ppm_per_hour=1e4)  # x1.01 at t
    cfg, url = _setup(tmp_path, commissioned, [refocus])
    true_K = commissioned.cell.camera.intrinsics
    assert commissioned.cell.intrinsics_at(t).fx == pytest.approx(1.01 * true_K.fx, rel=1e-12)
    code, out, err = _check_then_reanchor(cfg)
    assert code == 11, out + err
    assert "not re-anchored (nothing registered)" in err
    assert "the focal length changed by +" in err and "recalibrate the intrinsics" in err
    assert _hand_eye_versions(url) == 1


def test_a_nudge_at_the_same_focal_length_is_reanchored(
    tmp_path: Path, commissioned: Commissioned
) -> None:
    t = commissioned.clock() + 60_000_000_000
    nudge = Fault(FaultKind.NUDGE, t - 1, None, random_nudge(np.random.default_rng(1001)))
    cfg, url = _setup(tmp_path, commissioned, [nudge])
    code, out, err = _check_then_reanchor(cfg)
    assert code == 0, out + err
    data = json.loads(out)
    assert data["provisional"] is True and data["version"] == 2
    assert abs(data["focal_scale_change"]) < 0.005
    assert 3 * data["focal_scale_change_sigma"] < 0.01  # this scene resolves a 1 % change
    assert data["notes"] == []
    assert _hand_eye_versions(url) == 2
