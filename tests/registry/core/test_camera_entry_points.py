"""Every CameraModel entry point agrees with OpenCV called directly, for radtan with 0/4/5/8/12/14
coefficients and for the fisheye; the bundle adjustment's vectorised projection agrees with it.

Tolerances: projections 1e-9 px (the same OpenCV call), undistortion round trip 1e-8 px, the
point Jacobian 1e-3 px/m against central differences (h = 1e-7 m), PnP 1e-9 m / 1e-9 rad on exact
pixels.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from registry.core.camera import CameraModel
from registry.core.distortion import DistortionModel
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.handeye.model import Camera
from registry.core.handeye.projection import project as vectorised_project
from registry.core.rotations import R_from_rotvec

K = np.array([[610.0, 0.0, 322.5], [0.0, 612.0, 238.0], [0.0, 0.0, 1.0]])
SIZE = (640, 480)
COEFFS = {
    0: np.zeros(0),
    4: np.array([-0.21, 0.05, 1e-3, -8e-4]),
    5: np.array([-0.21, 0.05, 1e-3, -8e-4, -0.01]),
    8: np.array([1.2, 0.35, 6e-4, -4e-4, 0.01, 1.45, 0.62, 0.05]),
    12: np.array([-0.2, 0.04, 1e-3, -1e-3, 0.0, 0.01, 0.0, 0.0, 2e-3, -1e-3, 1e-3, 5e-4]),
    14: np.array(
        [-0.2, 0.04, 1e-3, -1e-3, 0.0, 0.01, 0.0, 0.0, 2e-3, -1e-3, 1e-3, 5e-4, 0.01, -0.02]
    ),
}
FISHEYE_D = np.array([0.041, -0.012, 0.0031, -0.0007])
T_TRUE = FramedTransform(
    "cam", "obj", T_from_R_t(R_from_rotvec([0.3, -0.2, 0.1]), [0.04, -0.03, 0.6])
)
P_OBJ = np.array([[x, y, z] for x in (-0.1, 0.0, 0.1) for y in (-0.08, 0.08) for z in (0.0, 0.02)])


def cameras() -> list[tuple[str, CameraModel]]:
    out = [(f"radtan-{n}", CameraModel(K, d, SIZE)) for n, d in COEFFS.items()]
    return [*out, ("fisheye", CameraModel(K, FISHEYE_D, SIZE, DistortionModel.FISHEYE))]


def cv_project(cam: CameraModel, P: np.ndarray, rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    if cam.is_fisheye:
        uv, _ = cv2.fisheye.projectPoints(P.reshape(-1, 1, 3), rvec, tvec, K, FISHEYE_D)
    else:
        uv, _ = cv2.projectPoints(P, rvec, tvec, K, np.asarray(cam.dist))
    return np.asarray(uv).reshape(-1, 2)


@pytest.mark.parametrize(("name", "cam"), cameras(), ids=[n for n, _ in cameras()])
def test_entry_points_agree_with_opencv(name: str, cam: CameraModel) -> None:
    rvec = cv2.Rodrigues(T_TRUE.R)[0]
    tvec = T_TRUE.t.reshape(3, 1).copy()
    truth = cv_project(cam, P_OBJ, rvec, tvec)
    np.testing.assert_allclose(cam.project_posed(P_OBJ, rvec, tvec), truth, atol=1e-9)
    np.testing.assert_allclose(cam.project_pose(P_OBJ, T_TRUE), truth, atol=1e-9)
    P_cam = T_TRUE.apply(P_OBJ)
    zero = np.zeros((3, 1))
    np.testing.assert_allclose(cam.project(P_cam), cv_project(cam, P_cam, zero, zero), atol=1e-9)
    # Undistortion inverts the projection.
    xy = cam.undistort_points(truth)
    np.testing.assert_allclose(xy, P_cam[:, :2] / P_cam[:, 2:], atol=1e-9)
    np.testing.assert_allclose(cam.distort_normalized(xy), truth, atol=1e-8)
    # The point Jacobian against central differences.
    J = cam.point_jacobian(P_cam)
    h = 1e-7
    for a in range(3):
        e = np.zeros(3)
        e[a] = h
        num = (cam.project(P_cam + e) - cam.project(P_cam - e)) / (2 * h)
        np.testing.assert_allclose(J[:, :, a], num, atol=1e-3, rtol=1e-6)
    # PnP (SQPnP, on undistorted points for the fisheye, then LM in the image) is exact.
    pnp = cam.solve_pnp(P_OBJ, truth)
    d_m, d_rad = pnp.T.distance_to(T_TRUE)
    assert d_m < 1e-9 and d_rad < 1e-9 and pnp.rms_px < 1e-8, (name, d_m, d_rad)


def test_fisheye_read_as_radtan_is_another_projection() -> None:
    fish = CameraModel(K, FISHEYE_D, SIZE, DistortionModel.FISHEYE)
    radtan = CameraModel(K, FISHEYE_D, SIZE)  # the same four numbers as k1, k2, p1, p2
    assert radtan.model is DistortionModel.RADTAN5
    gap = np.abs(fish.project_pose(P_OBJ, T_TRUE) - radtan.project_pose(P_OBJ, T_TRUE)).max()
    assert gap > 1.0


@pytest.mark.parametrize("n", [0, 4, 5, 8, 12])
def test_bundle_projection_matches_the_camera_model(n: int) -> None:
    """The hand-eye bundle's vectorised projection, built from the model at the boundary."""
    cam = CameraModel(K, COEFFS[n], SIZE)
    num = Camera.from_model(cam)
    P_cam = T_TRUE.apply(P_OBJ)
    np.testing.assert_allclose(
        vectorised_project(num.K, num.dist, P_cam), cam.project(P_cam), atol=1e-9
    )


def test_bundle_camera_refuses_what_it_cannot_project() -> None:
    from registry.errors import InvalidInput

    with pytest.raises(InvalidInput, match="fisheye camera has no vectorised projection"):
        Camera.from_model(CameraModel(K, FISHEYE_D, SIZE, DistortionModel.FISHEYE))
    with pytest.raises(InvalidInput, match="radtan14 camera"):
        Camera.from_model(CameraModel(K, COEFFS[14], SIZE))
