"""Fiducial check benchmark: noise floor, false alarms, nudge detection, time per check.

    python -m tests.benchmarks.bench_fiducial [--checks 2000] [--nudge-checks 500] [--quick]
    python -m tests.benchmarks.bench_fiducial --kinds-only [--kind-checks 40]

``--kinds`` / ``--kinds-only``: one marker vs boards (ChArUco, ArUco grid) on the 640x480 demo
camera and the 5 MP camera of the virtual cell: noise floor per axis and nudge detection
(``tests/benchmarks/fiducial_kinds.py``).

Scene: 5 MP camera (2448 x 2048, 3.45 um pixels) with an 8 mm lens (f = 2319 px), a 100 mm
DICT_5X5_250 marker at 1 m seen at ~25 deg, sensor noise (2 DN read + shot) and optical blur
(sigma 0.8 px), N = 5 frames per check, commissioning reference of 25 frames re-taken every 100
checks (so the false-alarm rate is over references too). Frames come from the synthetic warp in
``tests/synthetic_marker.py`` (the virtual cell's renderer replaces it when it lands).

The statistics run on a 700 x 700 crop around the marker (corner refinement is local, so the
corners are the same as on the full frame; see ``test_roi_search_matches_full_frame``); the
timing runs on full 5 MP frames against a baseline measured in the same run: one
``cv2.cvtColor`` BGR->grey of a 5 MP frame.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time

import cv2
import numpy as np
from prometheus_client import CollectorRegistry

from monitor.check.metrics import MonitorMetrics
from registry.core.camera import CameraModel
from registry.core.distortion import DistortionModel
from registry.core.drift import (
    DriftThresholds,
    Verdict,
    evaluate_check,
    noise_floor,
    required_noncentrality,
    threshold_warnings,
)
from registry.core.fiducial import MarkerFiducial, marker_object_points, roi_around
from registry.core.fiducial_check import measure_in_base
from registry.core.fiducial_measurement import FiducialMeasurement, pose_jacobian
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.rotations import R_from_rotvec
from tests.synthetic_marker import add_noise, make_K, nudge_camera, render_marker

SIZE = (2448, 2048)
F_PX = 8.0 / 0.00345
FID = MarkerFiducial("DICT_5X5_250", 7, 0.100)
N_FRAMES = 5
N_REF = 25
REF_EVERY = 100
BLUR = 0.8
T_CAM_FID = T_from_R_t(
    R_from_rotvec([0.35, 0.25, 0.05]) @ R_from_rotvec([math.pi, 0.0, 0.0]), [0.05, -0.03, 1.0]
)
BASE_CAM = FramedTransform(
    "base", "cam", T_from_R_t(R_from_rotvec([2.2, 0.2, -0.1]), [0.6, -0.2, 1.3])
)
TH = DriftThresholds(warn_mm=0.2, alarm_mm=0.5, warn_deg=0.05, alarm_deg=0.1)
DIST0 = np.zeros(5)


class Scene:
    """A fixed 700 x 700 crop around the marker and its intrinsics.

    ``renderer``: ``warp`` (the homography warp of ``tests/synthetic_marker.py``, pinhole) or
    ``cell`` (the virtual cell's ray-traced renderer with its 5 MP preset: f = 2464 px, radial
    distortion, vignetting, textured background); sensor noise is added per frame either way.
    """

    def __init__(self, renderer: str = "warp") -> None:
        self.renderer = renderer
        if renderer == "cell":
            from monitor.sim.presets import CAMERA_PRESETS

            cam = CAMERA_PRESETS["industrial-5mp"][2]
            self.camera = cam
            self.K, self.dist = np.asarray(cam.K, np.float64), np.asarray(cam.dist, np.float64)
        else:
            self.K, self.dist = make_K(F_PX, SIZE), DIST0
        rvec, _ = cv2.Rodrigues(T_CAM_FID[:3, :3])
        uv, _ = cv2.projectPoints(
            marker_object_points(FID.side_m), rvec, T_CAM_FID[:3, 3], self.K, self.dist
        )
        x0, y0, x1, y1 = roi_around(uv.reshape(-1, 2), SIZE, 230)
        self.box = (x0, y0, x1, y1)
        self.K_crop = self.K.copy()
        self.K_crop[0, 2] -= x0
        self.K_crop[1, 2] -= y0
        self.intr = CameraModel(self.K_crop, self.dist, (x1 - x0, y1 - y0), DistortionModel.RADTAN5)

    def full_frame(self, T_cam_fid: np.ndarray) -> np.ndarray:
        """Noise-free float32 frame (H, W) of the whole sensor."""
        if self.renderer == "cell":
            from monitor.sim.render import Placement, RenderSettings, make_background, render_scene
            from monitor.sim.textures import make_texture
            from registry.core.targets import parse_target_spec

            spec = parse_target_spec(f"aruco:{FID.dictionary}:{FID.marker_id}:{FID.side_m}")
            settings = RenderSettings(blur_sigma_px=BLUR, vignetting=0.15)
            img = render_scene(
                self.camera,
                [Placement(make_texture(spec), FramedTransform("cam", "fid", T_cam_fid))],
                settings=settings,
                background=make_background(SIZE, np.random.default_rng(12345)),
            )
            return img.astype(np.float32)
        return render_marker(FID, self.K, T_cam_fid, SIZE, blur_sigma_px=BLUR)

    def clean(self, T_cam_fid: np.ndarray) -> np.ndarray:
        x0, y0, x1, y1 = self.box
        return np.ascontiguousarray(self.full_frame(T_cam_fid)[y0:y1, x0:x1])

    def measure(
        self, clean: np.ndarray, n: int, rng: np.random.Generator, prior: FiducialMeasurement | None
    ) -> FiducialMeasurement:
        frames = [add_noise(clean, rng) for _ in range(n)]
        return measure_in_base(frames, FID, self.intr, BASE_CAM, None if prior is None else prior.T)


def run_checks(
    scene: Scene, clean: np.ndarray, refs: list[FiducialMeasurement], n: int, seed: int
) -> list[tuple]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        ref = refs[(i // REF_EVERY) % len(refs)]
        m = scene.measure(clean, N_FRAMES, rng, ref)
        out.append((evaluate_check(m, ref, TH), m, ref))
    return out


def corner_noise(scene: Scene, clean: np.ndarray, frames: int = 300) -> np.ndarray:
    """Per-corner (2, 2) covariance of detected corners about their mean, px^2: (4, 2, 2)."""
    from registry.core.fiducial import detect_marker, make_marker_detector

    det = make_marker_detector(FID.dictionary)
    rng = np.random.default_rng(99)
    uv = np.array([detect_marker(add_noise(clean, rng), FID, det) for _ in range(frames)])
    return np.array([np.cov(uv[:, j].T) for j in range(4)])


def crb_cov(scene: Scene, C_corner: np.ndarray, n: int) -> np.ndarray:
    """Cramér-Rao bound (6, 6) of (dtheta, dt) in cam for n frames with corner covariances."""
    T = FramedTransform("cam", "fid", T_CAM_FID)
    J = pose_jacobian(
        T, marker_object_points(FID.side_m), CameraModel(scene.K_crop, scene.dist, SIZE)
    )
    J = J.reshape(4, 2, 6)
    info = sum(J[j].T @ np.linalg.inv(C_corner[j]) @ J[j] for j in range(4))
    return np.linalg.inv(info) / n


def mdd_along(cov3: np.ndarray, u: np.ndarray, lam: float) -> float:
    return math.sqrt(lam / float(u @ np.linalg.solve(cov3, u)))


def detection_rate(results: list[tuple]) -> float:
    return sum(r[0].verdict is not Verdict.OK for r in results) / len(results)


def significance_rate(results: list[tuple]) -> float:
    hits = 0
    for outcome, _, _ in results:
        d = outcome.drift
        if d is not None:
            c = d.critical(TH.false_alarm_rate)
            hits += d.translation_stat > c or d.rotation_stat > c
    return hits / len(results)


def timing(scene: Scene, repeats: int) -> None:
    intr_full = CameraModel(scene.K, scene.dist, SIZE, DistortionModel.RADTAN5)
    clean = scene.full_frame(T_CAM_FID)
    rng = np.random.default_rng(5)
    frames = [add_noise(clean, rng) for _ in range(N_FRAMES)]
    ref = measure_in_base(frames, FID, intr_full, BASE_CAM)
    metrics = MonitorMetrics(
        CollectorRegistry(), version="bench", opencv=cv2.__version__, python=""
    )
    metrics.configure_camera("bench", interval_s=28800, thresholds=TH)
    bgr = cv2.cvtColor(frames[0], cv2.COLOR_GRAY2BGR)

    def one_check(prior: FiducialMeasurement | None) -> float:
        t0 = time.perf_counter()
        m = measure_in_base(frames, FID, intr_full, BASE_CAM, None if prior is None else prior.T)
        out = evaluate_check(m, ref, TH)
        metrics.observe_check("bench", out, time.time_ns(), 0.0)
        return time.perf_counter() - t0

    base = []
    for _ in range(20):
        t0 = time.perf_counter()
        cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
        base.append(time.perf_counter() - t0)
    b = statistics.median(base)
    with_roi = statistics.median(one_check(ref) for _ in range(repeats))
    full = statistics.median(one_check(None) for _ in range(repeats))
    print(f"baseline: cv2.cvtColor BGR->grey of one 5 MP frame: {b * 1e3:.2f} ms")
    print(
        f"one check, N={N_FRAMES} x 5 MP (detect + pose + combine + verdict + metrics), "
        f"searching where the reference is: {with_roi * 1e3:.1f} ms = {with_roi / b:.1f}x baseline"
    )
    print(
        f"one check, whole-frame search (no reference yet): {full * 1e3:.1f} ms "
        f"= {full / b:.1f}x baseline"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--checks", type=int, default=2000)
    ap.add_argument("--nudge-checks", type=int, default=500)
    ap.add_argument("--sweep-checks", type=int, default=100)
    ap.add_argument("--quick", action="store_true", help="200 / 100 / 40 checks, for a smoke run")
    ap.add_argument("--renderer", choices=["warp", "cell"], default="warp")
    ap.add_argument("--sweep-only", action="store_true", help="only the detection sweep")
    ap.add_argument("--kinds", action="store_true", help="also compare marker vs boards")
    ap.add_argument("--kinds-only", action="store_true", help="only compare marker vs boards")
    ap.add_argument("--kind-checks", type=int, default=40, help="checks per nudge in --kinds")
    a = ap.parse_args(argv)
    if a.kinds or a.kinds_only:
        from tests.benchmarks.fiducial_kinds import compare_kinds

        compare_kinds(a.kind_checks)
        if a.kinds_only:
            return 0
    if a.quick:
        a.checks, a.nudge_checks, a.sweep_checks = 200, 100, 40
    scene = Scene(a.renderer)
    print(
        f"renderer {a.renderer}: {SIZE[0]}x{SIZE[1]} px, f={scene.K[0, 0]:.0f} px, "
        f"dist {np.round(scene.dist, 4).tolist()}, 100 mm marker at "
        f"{T_CAM_FID[2, 3]:.2f} m, N={N_FRAMES}, reference N={N_REF}, blur {BLUR} px"
    )
    timing(scene, 5)
    t_start = time.perf_counter()
    clean0 = scene.clean(T_CAM_FID)
    rng = np.random.default_rng(1)
    n_refs = max(1, math.ceil(max(a.checks, a.nudge_checks) / REF_EVERY))
    refs = [scene.measure(clean0, N_REF, rng, None) for _ in range(n_refs)]
    truth = BASE_CAM.matrix @ T_CAM_FID
    err_mm = np.array([(r.T.t - truth[:3, 3]) @ BASE_CAM.R for r in refs]).mean(axis=0) * 1e3
    print(
        f"absolute error of the {N_REF}-frame reference vs ground truth, camera axes: "
        f"x {err_mm[0]:+.3f} y {err_mm[1]:+.3f} z {err_mm[2]:+.3f} mm "
        "(SUBPIX bias; cancels in drift)"
    )

    static = run_checks(scene, clean0, refs, 20 if a.sweep_only else a.checks, 2)
    fa = detection_rate(static)
    drifts = np.array(
        [np.r_[r[0].drift.rotation_rad, r[0].drift.translation_m] for r in static if r[0].drift]
    )
    cov_pred = np.mean([r[0].drift.cov for r in static if r[0].drift], axis=0)
    w, V = np.linalg.eigh(cov_pred[3:, 3:])
    emp_worst = float(np.sqrt(V[:, 2] @ np.cov(drifts[:, 3:].T) @ V[:, 2]))
    emp_best = float(np.sqrt(V[:, 0] @ np.cov(drifts[:, 3:].T) @ V[:, 0]))
    wr, Vr = np.linalg.eigh(cov_pred[:3, :3])
    emp_r = float(np.sqrt(Vr[:, 2] @ np.cov(drifts[:, :3].T) @ Vr[:, 2]))
    dof = float(np.median([r[0].drift.dof for r in static if r[0].drift]))
    floor = noise_floor(cov_pred, TH, dof)
    print(f"\nfalse alarms (verdict != ok, no drift): {fa * 100:.2f} % of {len(static)} checks")
    print(
        f"significant without drift (the test alone, alpha {TH.false_alarm_rate:g}, "
        f"dof {dof:.0f}): "
        f"{significance_rate(static) * 100:.2f} %"
    )
    print(
        "drift noise (check - reference), 1 sigma: translation worst axis "
        f"{emp_worst * 1e3:.4f} mm empirical vs {math.sqrt(w[2]) * 1e3:.4f} mm predicted "
        f"(ratio {emp_worst / math.sqrt(w[2]):.2f}); best axis {emp_best * 1e3:.5f} vs "
        f"{math.sqrt(w[0]) * 1e3:.5f} mm ({emp_best / math.sqrt(w[0]):.2f}); rotation worst "
        f"{math.degrees(emp_r):.5f} vs {math.degrees(math.sqrt(wr[2])):.5f} deg "
        f"({emp_r / math.sqrt(wr[2]):.2f})"
    )
    t_w, t_b = floor.translation_worst_m * 1e3, floor.translation_best_m * 1e3
    r_w, r_b = math.degrees(floor.rotation_worst_rad), math.degrees(floor.rotation_best_rad)
    print(
        f"predicted noise floor (min. detectable at {TH.false_alarm_rate:g} FA, "
        f"{TH.detection_probability:.0%} detection): translation {t_w:.4f} mm worst axis / "
        f"{t_b:.4f} mm best; rotation {r_w:.4f} / {r_b:.4f} deg"
    )
    for warning in threshold_warnings(TH, floor):
        print(f"threshold warning: {warning.message}")
    sig_c = [float(np.median([r[1].corner_sigma_px for r in static]))]
    print(f"estimated corner sigma (median over checks): {sig_c[0]:.4f} px")

    R_cb = BASE_CAM.R
    nudges = {
        "0.25 mm lateral (camera x)": T_from_R_t(np.eye(3), [0.25e-3, 0, 0]),
        "1 mm along the optical axis": T_from_R_t(np.eye(3), [0, 0, 1e-3]),
        "0.02 deg (camera pan about y)": T_from_R_t(
            R_from_rotvec([0, math.radians(0.02), 0]), [0, 0, 0]
        ),
    }
    print(f"\nnudges, thresholds warn {TH.warn_mm} mm / {TH.warn_deg} deg:")
    for k, (name, N) in enumerate([] if a.sweep_only else nudges.items()):
        res = run_checks(
            scene, scene.clean(nudge_camera(T_CAM_FID, N)), refs, a.nudge_checks, 10 + k
        )
        print(
            f"  {name}: detected (verdict != ok) in {detection_rate(res) * 100:.1f} % of "
            f"{len(res)} checks; significant in {significance_rate(res) * 100:.1f} %"
        )

    # Smallest nudge detected at 99 % (significance only, i.e. thresholds at zero), against the
    # monitor's predicted minimum detectable drift and the Cramér-Rao bound from the corner noise.
    C_corner = corner_noise(scene, clean0)
    crb = crb_cov(scene, C_corner, N_FRAMES) + crb_cov(scene, C_corner, N_REF)
    lam = required_noncentrality(TH.false_alarm_rate, TH.detection_probability, round(dof, 1))
    lam_crb = required_noncentrality(TH.false_alarm_rate, TH.detection_probability)
    print(
        f"\ncorner noise measured about the mean corner (300 frames): "
        f"{math.sqrt(np.mean([np.trace(c) / 2 for c in C_corner])):.4f} px per coordinate"
    )
    for axis, unit, mags in (
        (np.array([1.0, 0, 0]), "lateral", [0.010e-3, 0.015e-3, 0.020e-3, 0.030e-3]),
        (np.array([0, 0, 1.0]), "axial", [0.10e-3, 0.15e-3, 0.20e-3, 0.25e-3]),
    ):
        smallest = None
        for j, mag in enumerate(mags):
            res = run_checks(
                scene,
                scene.clean(nudge_camera(T_CAM_FID, T_from_R_t(np.eye(3), axis * mag))),
                refs,
                a.sweep_checks,
                100 + j,
            )
            rate = significance_rate(res)
            true_b = -(R_cb @ axis) * mag  # the fiducial moves opposite to the camera
            mean_b = np.mean([r[0].drift.translation_m for r in res if r[0].drift], axis=0)
            print(
                f"  {unit} {mag * 1e3:.3f} mm: significant in {rate * 100:.1f} % of {len(res)}; "
                f"mean measured drift {np.linalg.norm(mean_b) * 1e3:.4f} mm "
                f"(error {np.linalg.norm(mean_b - true_b) * 1e3:.4f} mm)"
            )
            if rate >= 0.99 and smallest is None:
                smallest = mag
        u = R_cb @ axis
        pred = mdd_along(cov_pred[3:, 3:], u, lam)
        crb_m = mdd_along(R_cb @ crb[3:, 3:] @ R_cb.T, u, lam_crb)  # known noise: chi-square
        s = "none" if smallest is None else f"{smallest * 1e3:.3f} mm"
        print(
            f"  {unit}: smallest detected at 99 %: {s}; monitor's predicted minimum "
            f"{pred * 1e3:.4f} mm; Cramér-Rao minimum {crb_m * 1e3:.4f} mm"
            + ("" if smallest is None else f" (smallest/CRB {smallest / crb_m:.2f})")
        )
    print(f"\nstatistics wall time: {time.perf_counter() - t_start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
