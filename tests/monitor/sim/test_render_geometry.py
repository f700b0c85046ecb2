"""The renderer is geometrically exact: detected corners agree with projected true corners.

Rendered without blur and noise through a strongly distorted camera (k1 = -0.32: ~17 px of
distortion at the image corners), calwatch's detectors (with the saddle refinement, the one
with the least corner noise) must find every target's corners within
0.05 px RMS of the projection of the true 3-D corners, with a mean offset below 0.02 px per axis,
over views that put the target into every image corner; the same for a fisheye camera. Measured
on this machine: 0.008-0.019 px RMS, mean offsets below 0.003 px. A biased renderer (half-pixel
shift, wrong distortion inverse, texel rounding, board layout error) fails this.
"""

from __future__ import annotations

import numpy as np
import pytest

from monitor.sim.render import Placement, RayMap, RenderSettings, render_scene
from monitor.sim.textures import make_texture
from registry.core.camera import CameraModel
from registry.core.detect import CornerRefinement, detect_target
from registry.core.distortion import DistortionModel
from registry.core.frames import FramedTransform
from registry.core.rotations import R_from_rotvec
from registry.core.targets import TargetSpec, parse_target_spec

K = np.array([[520.0, 0, 318.3], [0, 522.0, 241.7], [0, 0, 1]])
DIST = np.array([-0.32, 0.12, 0.0008, -0.0005, -0.02])
CAM = CameraModel(K, DIST, (640, 480))
FISHEYE = CameraModel(
    np.array([[400.0, 0, 321.2], [0, 401.0, 238.9], [0, 0, 1]]),
    np.array([0.08, -0.02, 0.005, -0.001]),
    (640, 480),
    DistortionModel.FISHEYE,
)
BORDER_PX = 10.0
CAMERAS = {"radtan": (CAM, 1.0), "fisheye": (FISHEYE, 0.8)}


@pytest.fixture(scope="module")
def rays() -> dict[str, RayMap]:
    return {name: RayMap.for_camera(cam) for name, (cam, _) in CAMERAS.items()}


def view(
    cam: CameraModel,
    spec: TargetSpec,
    rotvec: tuple[float, float, float],
    depth: float,
    aim_px: tuple[float, float],
) -> FramedTransform:
    """T_cam_target: target centre on the ray through pixel ``aim_px`` at ``depth`` m."""
    P = spec.object_points()
    R = R_from_rotvec(np.array(rotvec))
    if spec.kind == "aruco":  # the single-marker frame has z towards the viewer
        R = R @ np.diag([1.0, -1.0, -1.0])
    xy = cam.undistort_points(np.array([aim_px]))[0]
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = depth * np.array([xy[0], xy[1], 1.0]) - R @ P.mean(axis=0)
    return FramedTransform("cam", "target", T)


# (rotation vector rad, depth m, aim pixel): tilts of 20-30 deg about different axes, in-plane
# turns (incl. ~180 deg), targets pushed into the four distorted image corners.
VIEWS = [
    ((0.35, -0.2, 0.1), 1.0, (320, 240)),
    ((-0.4, 0.3, 2.0), 1.0, (215, 150)),
    ((0.3, 0.4, -1.0), 1.0, (430, 150)),
    ((0.1, -0.45, 3.0), 1.0, (210, 330)),
    ((-0.3, -0.35, 0.6), 1.0, (425, 330)),
]

CASES = {
    # spec, depth scale (m), min corners per view
    "chessboard": ("chessboard:8x5:0.02", 0.34),
    "charuco": ("charuco:5x7:0.03:0.015:DICT_6X6_250", 0.42),
    "charuco-legacy": ("charuco:6x6:0.028:0.014:DICT_5X5_250:legacy", 0.42),
    "aruco": ("aruco:DICT_5X5_250:7:0.06", 0.3),
    "arucogrid": ("arucogrid:DICT_6X6_250:3x3:0.04:0.01", 0.36),
}


@pytest.mark.parametrize("camera", sorted(CAMERAS))
@pytest.mark.parametrize("case", sorted(CASES))
def test_detected_corners_match_projection(case: str, camera: str, rays: dict[str, RayMap]) -> None:
    text, depth = CASES[case]
    cam, zoom = CAMERAS[camera]
    spec = parse_target_spec(text)
    tex = make_texture(spec)
    errors = []
    for rotvec, scale, aim in VIEWS:
        T = view(cam, spec, rotvec, depth * scale * zoom, aim)
        truth = cam.project_target(spec.object_points(), T)
        inside = (truth.min(axis=0) > BORDER_PX).all() & (
            truth < np.array([640, 480]) - BORDER_PX
        ).all()
        assert inside, f"{case}: test view {aim} puts corners off the image"
        img = render_scene(cam, [Placement(tex, T)], rays=rays[camera], settings=RenderSettings())
        det = detect_target(img, spec, refinement=CornerRefinement.CALWATCH)
        assert det.n >= 0.7 * spec.n_corners, f"{case} view {aim}: {det.n}/{spec.n_corners}"
        errors.append(det.image_points - cam.project_target(det.object_points, T))
    E = np.vstack(errors)
    rms = float(np.sqrt((E**2).sum(axis=1).mean()))
    mean = np.abs(E.mean(axis=0))
    assert rms <= 0.05, f"{case}: RMS {rms:.4f} px"
    assert mean.max() <= 0.02, f"{case}: mean offset {mean} px"


def test_view_through_distorted_corner_is_really_distorted() -> None:
    """Guard for the test above: the views reach parts of the image with strong distortion."""
    uv = np.array([[30.0, 25.0], [610.0, 455.0]])
    xy = CAM.undistort_points(uv)
    pinhole = xy * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    assert np.linalg.norm(pinhole - uv, axis=1).min() > 15.0


def test_chessboard_order_is_stable_under_any_in_plane_turn(rays: dict[str, RayMap]) -> None:
    """An odd x even square board keeps corner 0 at the same physical corner at 0..315 deg."""
    spec = parse_target_spec("chessboard:8x5:0.02")  # 9x6 squares
    tex = make_texture(spec)
    for turn_deg in range(0, 360, 45):
        T = view(CAM, spec, (0.25, -0.15, np.radians(turn_deg)), 0.34, (320, 240))
        img = render_scene(CAM, [Placement(tex, T)], rays=rays["radtan"])
        det = detect_target(img, spec, refinement=CornerRefinement.CALWATCH)
        assert det.n == spec.n_corners, turn_deg
        truth = CAM.project_target(det.object_points, T)
        assert np.abs(det.image_points - truth).max() < 0.1, turn_deg
