"""One marker vs boards as the monitor fiducial: noise floor per axis and nudge detection.

Part of ``bench_fiducial`` (``--kinds``). Scene: the virtual cell's geometry (``default_cell``:
the fiducial's face 0.6 m from the camera, tilted ~25 deg) through its ray-traced renderer, on
the 640x480 demo camera (``webcam-640``) and the 5 MP camera (``industrial-5mp``). Each fiducial
is rendered once noise-free (blur 0.6 px) on a crop around it, then every frame gets its own
sensor noise (2 DN read + shot). Reference: 20 frames; checks: N = 5 frames.

Printed per camera and fiducial: the predicted noise floor of a 5-frame check (minimum
detectable drift at 1e-3 false alarms, 99 % detection) along the camera axes x, y, z for
translation (mm) and rotation (deg), its ratio to the single marker's worst axis, and the share
of checks in which each nudge of the camera is significant and not ``ok`` (thresholds
``TH``).

Next to each floor, the Cramér-Rao floor of the fiducial's geometry
(``tests/benchmarks/fiducial_bound.py``, independent of the detector): the points its detector
uses at the corner noise measured for that kind (a marker's radial/tangential), at a common
0.1 px (geometry alone), and for a ChArUco board with its markers' corners added; per camera,
the marker's rotation floor over the plate-sized ChArUco's at the bound. The monitor's floor is
itself predicted from the measured corner noise through the same projection Jacobian, so
measured/bound at the measured noise is ~1 by construction (it checks that prediction's
plumbing; ``bench_fiducial``'s empirical scatter checks the prediction); the comparison at
0.1 px and with the marker corners is what says which geometry can do how well.
"""

from __future__ import annotations

import math

import numpy as np

from monitor.sim.fiducials import (
    fid_from_face,
    fiducial_extent,
    fiducial_target,
    fiducial_texture,
)
from monitor.sim.presets import CAMERA_PRESETS
from monitor.sim.render import Placement, RenderSettings, make_background, render_scene
from registry.core.camera import CameraModel
from registry.core.drift import (
    DriftThresholds,
    Verdict,
    configuration_check,
    evaluate_check,
    required_noncentrality,
)
from registry.core.fiducial import reproject, roi_around
from registry.core.fiducial_kinds import BoardFiducial, MarkerFiducial, parse_fiducial_spec
from registry.core.fiducial_measurement import FiducialMeasurement, measure_fiducial, to_base_frame
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.rotations import R_from_rotvec
from registry.core.targets import CharucoSpec
from tests.benchmarks.fiducial_bound import bound_floor, bound_points, pose_crb
from tests.synthetic_marker import add_noise

MARKER = "aruco:DICT_5X5_250:7:0.08"
MARKER_NAME = "one marker 80 mm (plate 128 mm)"
PLATE_CHARUCO_NAME = "ChArUco 4x4, 128 mm (the marker plate's size)"
KINDS = {
    MARKER_NAME: MARKER,
    PLATE_CHARUCO_NAME: "charuco:4x4:0.032:0.024:DICT_4X4_50",
    "ArUco grid 3x3, 110 mm": "arucogrid:DICT_4X4_50:3x3:0.03:0.01",
    "ChArUco 8x8, 240 mm (the demo's board)": "charuco:8x8:0.03:0.022:DICT_4X4_50",
}
COMMON_SIGMA_PX = 0.1
"""The corner noise of the bound that compares geometries alone."""
TH = DriftThresholds(warn_mm=0.2, alarm_mm=0.5, warn_deg=0.02, alarm_deg=0.05)
T_CAM_FACE = FramedTransform(
    "cam", "face", T_from_R_t(R_from_rotvec([np.pi + 0.35, 0.25, 0.2]), [0.03, -0.02, 0.6])
)
IDENTITY = FramedTransform("base", "cam", np.eye(4))
NUDGES = {
    "0.2 mm lateral": T_from_R_t(np.eye(3), [0.2e-3, 0, 0]),
    "1 mm axial": T_from_R_t(np.eye(3), [0, 0, 1e-3]),
    "0.05 deg tilt (about x)": T_from_R_t(R_from_rotvec([math.radians(0.05), 0, 0]), [0, 0, 0]),
}


class Crop:
    """The fiducial's window of a camera's frame and the intrinsics of that window."""

    def __init__(self, cam: CameraModel, spec: str) -> None:
        fid = parse_fiducial_spec(spec)
        self.fid = fid
        self.target = fiducial_target(spec)
        self.cam = cam
        self.T_cam_fid = T_CAM_FACE @ fid_from_face(self.target)
        x0, x1, y0, y1 = fiducial_extent(self.target)
        P = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
        uv = reproject(self.T_cam_fid, P, cam)
        self.box = roi_around(uv, cam.image_size, 60)
        x0, y0, x1, y1 = self.box
        self.K = np.array(cam.K, dtype=np.float64)
        self.K[0, 2] -= x0
        self.K[1, 2] -= y0
        self.size = (x1 - x0, y1 - y0)
        self.background = make_background(cam.image_size, np.random.default_rng(12345))

    def clean(self, T_cam_fid: FramedTransform) -> np.ndarray:
        img = render_scene(
            self.cam,
            [Placement(fiducial_texture(self.target), T_cam_fid)],
            settings=RenderSettings(blur_sigma_px=0.6),
            background=self.background,
        )
        x0, y0, x1, y1 = self.box
        return np.ascontiguousarray(img[y0:y1, x0:x1].astype(np.float32))

    def measure(
        self, clean: np.ndarray, n: int, rng: np.random.Generator, prior: FiducialMeasurement | None
    ) -> FiducialMeasurement:
        frames = [add_noise(clean, rng) for _ in range(n)]
        p = None if prior is None else IDENTITY.inverse() @ prior.T
        crop = CameraModel(self.K, self.cam.dist, self.size, self.cam.model)
        m = measure_fiducial(frames, self.fid, crop, p)
        return to_base_frame(m, IDENTITY)


def _axis_floor(cov3: np.ndarray, lam: float) -> list[float]:
    """Minimum detectable drift along x, y, z: sqrt(lam / (u^T C^-1 u))."""
    inv = np.linalg.inv(cov3)
    return [math.sqrt(lam / float(inv[k, k])) for k in range(3)]


def compare_kinds(checks: int, seed: int = 3) -> dict[tuple[str, str], tuple[float, float]]:
    """Print the comparison (module docstring); returns (camera, kind) -> worst-axis floor
    (mm, deg)."""
    out: dict[tuple[str, str], tuple[float, float]] = {}
    for preset in ("webcam-640", "industrial-5mp"):
        cam = CAMERA_PRESETS[preset][2]
        print(f"\n{preset}: {cam.image_size[0]}x{cam.image_size[1]} px, f {cam.fx:.0f} px, 0.6 m")
        base_r = base_t = math.nan
        bounds: dict[str, dict[str, tuple[float, float]]] = {}
        for name, spec in KINDS.items():
            crop = Crop(cam, spec)
            rng = np.random.default_rng(seed)
            clean0 = crop.clean(crop.T_cam_fid)
            ref = crop.measure(clean0, 20, rng, None)
            floor, _ = configuration_check(ref, 5, TH)
            cov = ref.cov * (1.0 + ref.n_frames / 5)
            dof = float(ref.dof)
            lam = required_noncentrality(TH.false_alarm_rate, TH.detection_probability, dof)
            t_ax = [1e3 * v for v in _axis_floor(cov[3:, 3:], lam)]
            r_ax = [math.degrees(v) for v in _axis_floor(cov[:3, :3], lam)]
            t_w, r_w = 1e3 * floor.translation_worst_m, math.degrees(floor.rotation_worst_rad)
            if spec == MARKER:
                base_t, base_r = t_w, r_w
            out[(preset, name)] = (t_w, r_w)
            print(
                f"  {name} [{spec}]: corner sigma {ref.corner_sigma_px:.3f} px\n"
                f"    floor translation x {t_ax[0]:.3f} y {t_ax[1]:.3f} z {t_ax[2]:.3f} mm "
                f"(worst axis {t_w:.3f} mm, {base_t / t_w:.1f}x below the marker); rotation "
                f"x {r_ax[0]:.4f} y {r_ax[1]:.4f} z {r_ax[2]:.4f} deg (worst axis {r_w:.4f} "
                f"deg, {base_r / r_w:.1f}x below the marker)"
            )
            bounds[name] = _bounds(crop, ref, (t_w, r_w))
            for nudge_name, N in NUDGES.items():
                T_new = FramedTransform("cam", "cam", N).inverse() @ crop.T_cam_fid
                clean1 = crop.clean(T_new)
                hits = alarms = 0
                for _ in range(checks):
                    outcome = evaluate_check(crop.measure(clean1, 5, rng, ref), ref, TH)
                    d = outcome.drift
                    if d is not None:
                        c = d.critical(TH.false_alarm_rate)
                        hits += d.translation_stat > c or d.rotation_stat > c
                    alarms += outcome.verdict is not Verdict.OK
                print(
                    f"    nudge {nudge_name}: significant in {100 * hits / checks:.0f} %, "
                    f"not ok in {100 * alarms / checks:.0f} % of {checks} checks"
                )
        _bound_ratios(bounds)
    return out


def _bounds(
    crop: Crop, ref: FiducialMeasurement, measured: tuple[float, float]
) -> dict[str, tuple[float, float]]:
    """Print and return the Cramér-Rao floors (worst-axis mm, deg) of the fiducial's geometry
    (``tests/benchmarks/fiducial_bound.py``): its detector's points at the measured corner
    sigma and at a common 0.1 px, and for ChArUco its markers' corners added."""
    out: dict[str, tuple[float, float]] = {}
    variants = [("points", False)]
    if isinstance(crop.fid, BoardFiducial) and isinstance(crop.fid.spec, CharucoSpec):
        variants.append(("+markers", True))
    parts = []
    for label, with_markers in variants:
        P = bound_points(crop.fid, with_marker_corners=with_markers)
        square = isinstance(crop.fid, MarkerFiducial)
        for sigma_name, sigma in (("measured", ref.corner_sigma_px), ("0.1px", COMMON_SIGMA_PX)):
            rt = ref.corner_sigma_rt_px if square and sigma_name == "measured" else None
            crb = pose_crb(crop.T_cam_fid, P, crop.cam, sigma, rt)
            f = bound_floor(ref, crb, 5, TH)
            t, r = 1e3 * f.translation_worst_m, math.degrees(f.rotation_worst_rad)
            out[f"{label} {sigma_name}"] = (t, r)
            what = "the detector's" if not with_markers else "chessboard + marker corners,"
            extra = ""
            if sigma_name == "measured" and not with_markers:
                extra = f" (measured/bound {measured[0] / t:.2f} / {measured[1] / r:.2f})"
            noise = f"{sigma:.3f} px" if rt is None else f"{rt[0]:.3f}/{rt[1]:.3f} px (r/t)"
            parts.append(f"{what} {len(P)} points at {noise}: {t:.3f} mm / {r:.4f} deg{extra}")
    print("    Cramér-Rao floor (worst axis): " + "; ".join(parts))
    return out


def _bound_ratios(bounds: dict[str, dict[str, tuple[float, float]]]) -> None:
    """The rotation floor of the one marker over the plate-sized ChArUco's, at the bound."""
    marker = bounds[MARKER_NAME]
    board = bounds[PLATE_CHARUCO_NAME]
    ratios = ", ".join(
        f"{key}: {marker['points ' + key.split()[-1]][1] / board[key][1]:.2f}x"
        for key in ("points measured", "points 0.1px", "+markers measured", "+markers 0.1px")
    )
    print(f"  rotation floor marker / ChArUco 4x4 at the bound ({ratios})")
