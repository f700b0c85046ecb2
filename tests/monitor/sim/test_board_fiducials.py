"""Board and marker-plate fiducials on the virtual cell's renderer: pose, occlusion, fisheye,
verdicts and the commissioning floor (small 320x240 frames)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from monitor.check.capture import open_camera
from monitor.check.commission import commission
from monitor.config import CameraConfig
from monitor.sim.cell import ManualClock
from monitor.sim.fiducials import fid_from_face, fiducial_target, fiducial_texture
from monitor.sim.render import Placement, RayMap, RenderSettings, render_scene
from monitor.sim.scenarios import register_truth
from monitor.sim.textures import make_plate_texture
from registry.core.camera import CameraModel
from registry.core.distortion import DistortionModel
from registry.core.drift import CalibrationVersions, DriftThresholds, Verdict
from registry.core.fiducial_check import check_fiducial, measure_in_base
from registry.core.fiducial_kinds import parse_fiducial_spec
from registry.core.fiducial_measurement import FiducialMeasurement, measure_fiducial
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.rotations import R_from_rotvec
from registry.store import Registry
from tests.monitor.cellkit import T0_NS, migrated_sqlite

CHARUCO = "charuco:5x5:0.03:0.022:DICT_4X4_50"
GRID = "arucogrid:DICT_4X4_50:3x3:0.03:0.01"
PLATE = "markerplate:DICT_4X4_50:0.03:1@-0.05,0.05;2@0.05,0.05;3@0.05,-0.05;4@-0.05,-0.05,90"
SIZE = (320, 240)
K = np.array([[300.0, 0.0, 161.2], [0.0, 300.0, 119.4], [0.0, 0.0, 1.0]])
RADTAN = CameraModel(K, np.array([-0.12, 0.05, 0.0, 0.0, 0.0]), SIZE)
FISHEYE = CameraModel(K, np.array([-0.03, 0.01, -0.004, 0.0]), SIZE, DistortionModel.FISHEYE)
T_CAM_FACE = FramedTransform(
    "cam", "face", T_from_R_t(R_from_rotvec([np.pi + 0.35, 0.25, 0.2]), [0.01, -0.01, 0.36])
)
SETTINGS = RenderSettings(blur_sigma_px=0.6, read_noise_dn=1.5, shot_gain_e_per_dn=8.0)
BASE_CAM = FramedTransform("base", "cam", T_from_R_t(R_from_rotvec([2.0, 0.1, 0.0]), [0.4, 0, 1]))
SET = CalibrationVersions("intrinsics/1", "hand-eye/1")
TH = DriftThresholds(warn_mm=0.5, alarm_mm=1.0, warn_deg=0.1, alarm_deg=0.2)


def _render(
    spec: str,
    cam: CameraModel,
    rng: np.random.Generator,
    n: int,
    *,
    T_cam_face: FramedTransform = T_CAM_FACE,
    cover: list[tuple[float, float, float, float]] | None = None,
) -> tuple[list[np.ndarray], FramedTransform]:
    """``n`` frames of fiducial ``spec``; ``cover[i]``: a plain card over the face's rectangle
    (x0, x1, y0, y1) m in frame i (1 mm in front of it)."""
    target = fiducial_target(spec)
    T_cam_fid = T_cam_face @ fid_from_face(target)
    rays = RayMap.for_camera(cam)
    out = []
    for i in range(n):
        placements = [Placement(fiducial_texture(target), T_cam_fid)]
        if cover is not None:
            card = make_plate_texture(cover[i % len(cover)], np.zeros((0, 2)), 0.0)
            lift = FramedTransform("face", "card", T_from_R_t(np.eye(3), [0, 0, 1e-3]))
            placements.insert(0, Placement(card, T_cam_face @ lift))
        out.append(render_scene(cam, placements, settings=SETTINGS, rng=rng, rays=rays))
    return out, T_cam_fid


def _errors(m: FiducialMeasurement, truth: FramedTransform) -> tuple[float, float]:
    t_mm, r_rad = m.T.distance_to(truth)
    return 1000.0 * t_mm, math.degrees(r_rad)


@pytest.mark.parametrize("spec", [CHARUCO, GRID, PLATE])
def test_pose_of_every_kind_within_tolerance(spec: str) -> None:
    frames, truth = _render(spec, RADTAN, np.random.default_rng(3), 4)
    m = measure_fiducial(frames, parse_fiducial_spec(spec), RADTAN)
    t_mm, r_deg = _errors(m, truth)
    assert t_mm < 1.0 and r_deg < 0.3, (t_mm, r_deg)
    # The stated uncertainty is of the size of the error (not absurdly small or large).
    assert 1e-3 < math.degrees(m.rotation_sigma_rad[-1]) < 0.3
    assert m.n_frames == 4 and m.corner_sigma_px < 0.3


@pytest.mark.parametrize("spec", [CHARUCO, PLATE])
def test_partly_occluded_board_still_measures(spec: str) -> None:
    """A card over the left third in every frame, and one that moves between frames (each
    frame sees another subset of corners): the pose stays within tolerance."""
    fixed = [(-0.2, -0.02, -0.2, 0.2)]
    moving = [(-0.2, -0.02, -0.2, 0.2), (0.02, 0.2, -0.2, 0.2), (-0.2, 0.2, 0.02, 0.2)]
    fid = parse_fiducial_spec(spec)
    for cover in (fixed, moving):
        frames, truth = _render(spec, RADTAN, np.random.default_rng(5), 4, cover=cover)
        m = measure_fiducial(frames, fid, RADTAN)
        t_mm, r_deg = _errors(m, truth)
        assert t_mm < 1.5 and r_deg < 0.5, (cover, t_mm, r_deg)


def test_board_hidden_below_the_minimum_is_not_found() -> None:
    """Only one column of the ChArUco board left uncovered: too few points in every frame."""
    frames, _ = _render(
        CHARUCO, RADTAN, np.random.default_rng(6), 3, cover=[(-0.2, 0.03, -0.2, 0.2)]
    )
    intr = RADTAN
    ref_frames, _ = _render(CHARUCO, RADTAN, np.random.default_rng(7), 3)
    fid = parse_fiducial_spec(CHARUCO)
    ref = measure_in_base(ref_frames, fid, intr, BASE_CAM)
    out, m = check_fiducial(frames, fid, intr, BASE_CAM, ref, SET, SET, TH)
    assert out.verdict is Verdict.FAILED and m is None
    assert out.reason is not None and out.reason.value == "fiducial-not-found", out.detail


def test_fisheye_camera_board_pose() -> None:
    frames, truth = _render(CHARUCO, FISHEYE, np.random.default_rng(8), 4)
    fid = parse_fiducial_spec(CHARUCO)
    m = measure_fiducial(frames, fid, FISHEYE)
    t_mm, r_deg = _errors(m, truth)
    assert t_mm < 1.0 and r_deg < 0.3, (t_mm, r_deg)
    # Read as radtan, the same four coefficients put the board somewhere else.
    wrong = measure_fiducial(frames, fid, CameraModel(K, np.r_[FISHEYE.dist, 0.0], SIZE))
    assert _errors(wrong, truth)[0] > 3 * t_mm


def test_check_verdicts_with_a_board() -> None:
    """Static: ok; the camera nudged by 1.5 mm and 0.3 deg: alarm; both through check_fiducial."""
    fid = parse_fiducial_spec(CHARUCO)
    intr = RADTAN
    rng = np.random.default_rng(9)
    ref_frames, _ = _render(CHARUCO, RADTAN, rng, 8)
    ref = measure_in_base(ref_frames, fid, intr, BASE_CAM)
    static, _ = _render(CHARUCO, RADTAN, rng, 4)
    out, m = check_fiducial(static, fid, intr, BASE_CAM, ref, SET, SET, TH)
    assert out.verdict is Verdict.OK and m is not None, out.detail
    # The camera moves by T_cam_camnew: the face seen from the new camera is its inverse @ ...
    nudge = FramedTransform(
        "cam", "cam", T_from_R_t(R_from_rotvec([0.0, math.radians(0.3), 0.0]), [1.5e-3, 0, 0])
    )
    moved, _ = _render(CHARUCO, RADTAN, rng, 4, T_cam_face=nudge.inverse() @ T_CAM_FACE)
    out, m = check_fiducial(moved, fid, intr, BASE_CAM, ref, SET, SET, TH)
    assert out.verdict is Verdict.ALARM, out.detail
    assert out.drift is not None and out.drift.rotation_deg == pytest.approx(0.3, abs=0.05)


def test_commissioning_reports_the_floor_of_a_board(tmp_path: Path) -> None:
    """Commissioning a ChArUco board on the demo camera: the predicted floor is reported, and
    its rotation floor is far below a single marker's (~0.5 deg there)."""
    clock = ManualClock(T0_NS)
    registry = Registry.open(migrated_sqlite(tmp_path / "c.db"), clock=clock)
    cfg = CameraConfig.model_validate(
        {
            "serial": "SIM-BOARD",
            "lens": "c270-fixed-focus",
            "source": "sim:demo",
            "fiducial": "charuco:6x6:0.035:0.026:DICT_4X4_50",
            "warn_mm": 1.0,
            "alarm_mm": 2.0,
            "warn_deg": 0.01,
            "alarm_deg": 0.5,
        }
    )
    with open_camera(cfg.source, clock, serial=cfg.serial, fiducial=cfg.fiducial) as cam:
        assert cam.cell is not None
        register_truth(registry, cam.cell, cfg.lens)
        done = commission(cfg, cam, registry, clock(), frames=4)
    payload = done.result.version.artefact.payload
    assert getattr(payload, "fiducial_spec", None) == cfg.fiducial
    floor_deg = math.degrees(done.floor.rotation_worst_rad)
    assert 0.0 < floor_deg < 0.25, floor_deg
    assert 0.0 < done.floor.translation_worst_m < 1.5e-3
    assert [w.threshold for w in done.warnings] == ["warn_deg"]  # 0.01 deg is below the floor
    registry.engine.dispose()
