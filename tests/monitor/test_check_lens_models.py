"""Fiducial checks through the exact distortion model of the registered intrinsics (issue 13).

``load_snapshot`` dropped the model, so a fisheye camera's four ``k1..k4`` were projected as radtan
``k1, k2, p1, p2``: the fiducial was measured ~105 mm and 30 deg off its true pose at 30 deg off
axis (0.52 px reprojection RMS against ~0.05). The drift stayed ~0 because reference and check
were wrong alike, so only the truth of the virtual cell shows it. What must hold: on a fisheye and
on a radtan8 (rational) camera, commissioning and an undisturbed check find the fiducial where the
cell put it, at the reprojection error of a radtan camera, and the check is ``ok`` with ~0 drift.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
from prometheus_client import CollectorRegistry

from monitor.check.calibration import load_snapshot
from monitor.check.capture import CameraHandle
from monitor.check.checks import CheckRunner
from monitor.check.commission import commission
from monitor.check.metrics import MonitorMetrics
from monitor.check.store import Trigger
from monitor.sim.cell import ManualClock, VirtualCamera, VirtualCell, VirtualRobot
from monitor.sim.scenarios import make_scenario, register_truth
from registry.core.camera import CameraModel
from registry.core.distortion import DistortionModel
from registry.core.drift import Verdict
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.rotations import R_from_rotvec
from registry.store import Registry
from tests.monitor.cellkit import T0_NS, camera_config, migrated_sqlite

# 640x480, ~120 deg horizontal field of view (equidistant fisheye).
FISHEYE = CameraModel(
    np.array([[262.0, 0.0, 321.5], [0.0, 262.5, 238.9], [0.0, 0.0, 1.0]]),
    np.array([0.041, -0.012, 0.0031, -0.0007]),
    (640, 480),
    DistortionModel.FISHEYE,
)
# 640x480 behind a wide lens described by OpenCV's rational model (8 coefficients).
RATIONAL = CameraModel(
    np.array([[400.0, 0.0, 319.2], [0.0, 400.6, 240.8], [0.0, 0.0, 1.0]]),
    np.array([1.2, 0.35, 0.0006, -0.0004, 0.01, 1.45, 0.62, 0.05]),
    (640, 480),
)
# Truth tolerances. A single 0.1 m marker at 0.6 m is measured a few mm long along the line of
# sight by its sub-pixel corners (PITFALLS: SUBPIX depth bias); with f = 262 px a pinhole camera
# of the same K shows 3-6 mm. Reprojection RMS of a radtan camera here: 0.03-0.07 px.
TRUTH_MM = 8.0
TRUTH_DEG = 1.0
RMS_PX = 0.15


@dataclass
class Cell:
    registry: Registry
    clock: ManualClock
    cell: VirtualCell
    camera: CameraHandle


def off_axis_cell(tmp: Path, lens: CameraModel, angle_deg: float) -> Cell:
    """The ``sim:demo`` cell seen through ``lens``, its fiducial swung ``angle_deg`` off the
    optical axis about the camera (still facing it), true intrinsics and hand-eye registered."""
    clock = ManualClock(T0_NS)
    registry = Registry.open(migrated_sqlite(tmp / "calwatch.db"), clock=clock)
    cfg = camera_config()
    cell = make_scenario("demo", serial=cfg.serial, fiducial=cfg.fiducial, clock=clock)
    cell.camera = replace(cell.camera, intrinsics=lens)
    X = cell.rig.X  # T_base_cam (eye-to-hand)
    swing = R_from_rotvec(np.array([0.0, np.radians(angle_deg), 0.0]))
    T_cam_cam = FramedTransform("cam", "cam", T_from_R_t(swing, np.zeros(3)))
    cell.T_base_fid = X @ T_cam_cam @ X.inverse() @ cell.T_base_fid
    register_truth(registry, cell, cfg.lens)
    return Cell(registry, clock, cell, CameraHandle(VirtualCamera(cell), VirtualRobot(cell), cell))


@pytest.mark.parametrize(
    ("lens", "model", "angle_deg"),
    [(FISHEYE, DistortionModel.FISHEYE, 30.0), (RATIONAL, DistortionModel.RADTAN8, 25.0)],
    ids=["fisheye", "radtan8"],
)
def test_check_measures_the_true_fiducial_through_the_exact_lens_model(
    tmp_path: Path, lens: CameraModel, model: DistortionModel, angle_deg: float
) -> None:
    k = off_axis_cell(tmp_path, lens, angle_deg)
    cfg = camera_config()
    try:
        snap = load_snapshot(k.registry, cfg.serial, cfg.lens, k.clock())
        assert snap.intrinsics is not None and snap.intrinsics.model is model
        truth = k.cell.T_base_fid
        done = commission(cfg, k.camera, k.registry, k.clock(), frames=6)
        err_m, err_rad = done.measurement.T.distance_to(truth)
        assert err_m < TRUTH_MM / 1000 and np.degrees(err_rad) < TRUTH_DEG, (err_m, err_rad)
        assert done.measurement.rms_px < RMS_PX
        k.clock.advance(3600)
        metrics = MonitorMetrics(CollectorRegistry(), version="t", opencv="5", python="3")
        metrics.configure_camera(cfg.serial, interval_s=3600, thresholds=cfg.thresholds())
        res = CheckRunner(cfg, k.camera, k.registry, k.clock, metrics).run(Trigger.MANUAL)
        assert res.record.verdict is Verdict.OK, res.outcome.detail
        assert res.record.translation_drift_m is not None
        assert res.record.translation_drift_m < 0.5e-3
        assert res.measurement is not None
        err_m, err_rad = res.measurement.T.distance_to(truth)
        assert err_m < TRUTH_MM / 1000 and np.degrees(err_rad) < TRUTH_DEG, (err_m, err_rad)
        assert res.measurement.rms_px < RMS_PX
    finally:
        k.registry.close()
