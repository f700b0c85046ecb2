"""Camera model: validation, projection against OpenCV, exact undistortion round trips."""

from __future__ import annotations

import numpy as np
import pytest

from registry.core.camera import CameraModel
from registry.core.distortion import DistortionModel
from registry.core.frames import FramedTransform
from registry.errors import InvalidInput

K = np.array([[500.0, 0, 320], [0, 505.0, 240], [0, 0, 1]])
RADTAN = np.array([-0.35, 0.15, 0.001, -0.0008, -0.03])


def grid(w: int, h: int, step: int) -> np.ndarray:
    u, v = np.meshgrid(np.arange(0, w, step, float), np.arange(0, h, step, float))
    return np.column_stack([u.ravel(), v.ravel()])


@pytest.mark.parametrize(
    ("dist", "model"),
    [
        (RADTAN, "radtan"),
        (np.r_[RADTAN, 0.01, -0.02, 0.003], "radtan"),
        (np.r_[RADTAN, 0.01, -0.02, 0.003, 1e-3, -1e-3, 2e-4, 1e-4], "radtan"),
        (np.array([0.05, -0.01, 0.002, -0.0005]), DistortionModel.FISHEYE),
    ],
)
def test_undistort_is_exact_inverse(dist: np.ndarray, model: DistortionModel | str) -> None:
    cam = CameraModel(K, dist, (640, 480), model)
    uv = grid(640, 480, 7)
    xy = cam.undistort_points(uv)
    back = cam.distort_normalized(xy)
    assert np.abs(back - uv).max() < 1e-6


def test_project_matches_pinhole_without_distortion() -> None:
    cam = CameraModel(K, np.zeros(5), (640, 480))
    P = np.array([[0.1, -0.05, 1.0], [0.0, 0.0, 2.0]])
    uv = cam.project(P)
    assert np.allclose(uv[0], [320 + 500 * 0.1, 240 - 505 * 0.05])
    assert np.allclose(uv[1], [320, 240])


def test_project_target_uses_transform() -> None:
    cam = CameraModel(K, RADTAN, (640, 480))
    T = np.eye(4)
    T[:3, 3] = (0.0, 0.0, 1.0)
    uv = cam.project_target(np.zeros((1, 3)), FramedTransform("cam", "target", T))
    assert np.allclose(uv, [[320, 240]])
    with pytest.raises(InvalidInput, match="from 'cam'"):
        cam.project_target(np.zeros((1, 3)), FramedTransform("base", "target", T))


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"K": np.eye(2)}, "shape"),
        ({"K": np.diag([-1.0, 1.0, 1.0])}, "fx, fy > 0"),
        ({"dist": np.zeros(6)}, "expected one of"),
        ({"dist": np.zeros(5), "model": DistortionModel.FISHEYE}, "expected 4"),
        ({"image_size": (0, 480)}, "positive"),
    ],
)
def test_bad_camera(kwargs: dict[str, object], fragment: str) -> None:
    args: dict[str, object] = {"K": K, "dist": RADTAN, "image_size": (640, 480)}
    args.update(kwargs)
    with pytest.raises(InvalidInput, match=fragment):
        CameraModel(**args)  # type: ignore[arg-type]


def test_points_behind_camera_rejected() -> None:
    cam = CameraModel(K, RADTAN, (640, 480))
    with pytest.raises(InvalidInput, match="behind"):
        cam.project([[0.0, 0.0, -1.0]])
    with pytest.raises(InvalidInput, match=r"expected \(N, 3\)"):
        cam.project(np.zeros((2, 2)))


def test_dict_round_trip_and_focal_scale() -> None:
    cam = CameraModel(K, RADTAN, (640, 480))
    back = CameraModel.from_dict(cam.to_dict())
    assert np.array_equal(back.K, cam.K) and np.array_equal(back.dist, cam.dist)
    assert back.image_size == (640, 480) and back.model is DistortionModel.RADTAN5
    assert cam.to_dict()["model"] == "radtan"  # the family: the stored form is unchanged
    assert cam.with_focal_scale(1 + 1e-4).fx == pytest.approx(500.05)
    with pytest.raises(InvalidInput, match="image_size"):
        CameraModel.from_dict({"K": K.tolist()})
