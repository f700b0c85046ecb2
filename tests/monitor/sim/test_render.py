"""Renderer: exact area coverage, occlusion, image formation, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from monitor.sim.render import (
    Placement,
    RayMap,
    RenderSettings,
    RenderTimings,
    fibonacci_lattice,
    make_background,
    render_scene,
)
from monitor.sim.textures import make_plate_texture, make_texture
from registry.core.camera import CameraModel
from registry.core.detect import detect_target
from registry.core.distortion import DistortionModel
from registry.core.frames import FramedTransform
from registry.core.targets import parse_target_spec
from registry.errors import InvalidInput

PINHOLE = CameraModel(
    np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]]), np.zeros(5), (640, 480)
)


def at(x: float, y: float, z: float, child: str = "target") -> FramedTransform:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return FramedTransform("cam", child, T)


def coverage(a: float, b: float, c: np.ndarray) -> np.ndarray:
    """Overlap of the pixels centred at c with the interval [a, b] (px)."""
    return np.clip(np.minimum(b, c + 0.5) - np.maximum(a, c - 0.5), 0, 1)


def test_fronto_parallel_chessboard_is_area_exact() -> None:
    """Each pixel equals the analytic area average of the board: no half-pixel shift."""
    spec = parse_target_spec("chessboard:9x6:0.02")
    s = RenderSettings(supersample=89, black_dn=0, white_dn=200, back_dn=90)
    img = render_scene(
        PINHOLE, [Placement(make_texture(spec), at(0.0123, -0.0071, 0.5))], settings=s
    )
    u0, v0, sq = 320 + 500 * 0.0123 / 0.5, 240 - 500 * 0.0071 / 0.5, 20.0
    us, vs = np.arange(640.0), np.arange(480.0)
    black = np.zeros((480, 640))
    for i in range(10):
        for j in range(7):
            if (i + j) % 2 == 0:
                black += np.outer(
                    coverage(v0 + (j - 1) * sq, v0 + j * sq, vs),
                    coverage(u0 + (i - 1) * sq, u0 + i * sq, us),
                )
    plate = np.outer(
        coverage(v0 - 2 * sq, v0 + 7 * sq, vs), coverage(u0 - 2 * sq, u0 + 10 * sq, us)
    )
    expected = 200 * (plate - black) + 90 * (1 - plate)
    err = img.astype(float) - expected
    assert np.abs(err).max() <= 2.01  # uint8 rounding + 1/89 lattice quantisation
    assert abs(err.mean()) < 0.01


def test_lattice_is_centred_and_stratified() -> None:
    du, dv = fibonacci_lattice(55)
    assert abs(du.mean()) < 1e-12 and abs(dv.mean()) < 1e-12
    assert len(np.unique(np.round(du, 9))) == 55 and len(np.unique(np.round(dv, 9))) == 55
    with pytest.raises(InvalidInput, match="Fibonacci"):
        fibonacci_lattice(64)


def test_nearest_plate_occludes() -> None:
    board = make_texture(parse_target_spec("chessboard:9x6:0.02"))
    plate = make_plate_texture((-0.03, 0.03, -0.03, 0.03), np.zeros((1, 2)), 0.005)
    s = RenderSettings(black_dn=0, white_dn=200)
    behind = render_scene(
        PINHOLE,
        [Placement(board, at(-0.08, -0.05, 0.5)), Placement(plate, at(0.0, 0.0, 0.3, "obj"))],
        settings=s,
    )
    assert behind[240, 320] == round(200 * 0.08)  # the dark keypoint disc of the near plate
    assert behind[245, 305] == round(200 * 0.7)  # plate shade covers the board
    only = render_scene(PINHOLE, [Placement(board, at(-0.08, -0.05, 0.5))], settings=s)
    assert only[245, 305] in (0, 200)


def test_back_of_board_is_blank() -> None:
    spec = parse_target_spec("charuco:5x7:0.04:0.02:DICT_6X6_250")
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # turned around: the printed side faces away
    T[:3, 3] = (-0.1, 0.14, 0.6)
    img = render_scene(
        PINHOLE, [Placement(make_texture(spec), FramedTransform("cam", "target", T))]
    )
    assert not detect_target(img, spec).found
    assert np.ptp(img[200:280, 280:360]) == 0


def test_image_formation_keeps_detection() -> None:
    """Blur, noise, vignetting, gradient and clutter: still a realistic, detectable frame."""
    spec = parse_target_spec("charuco:5x7:0.03:0.015:DICT_6X6_250")
    rng = np.random.default_rng(7)
    s = RenderSettings(
        blur_sigma_px=0.8, read_noise_dn=2.0, shot_gain_e_per_dn=8.0, gradient=0.3, vignetting=0.3
    )
    bg = make_background((640, 480), rng)
    timings = RenderTimings()
    T = at(-0.075, -0.105, 0.42)
    img = render_scene(
        PINHOLE,
        [Placement(make_texture(spec), T)],
        settings=s,
        rng=rng,
        background=bg,
        timings=timings,
    )
    assert img.dtype == np.uint8 and img.shape == (480, 640)
    assert timings.total > 0 and timings.sampling > 0
    det = detect_target(img, spec)
    assert det.n == spec.n_corners
    err = det.image_points - PINHOLE.project_target(det.object_points, T)
    assert np.sqrt((err**2).sum(1).mean()) < 0.15
    flat = render_scene(
        PINHOLE, [], settings=RenderSettings(read_noise_dn=3.0), rng=np.random.default_rng(1)
    )
    assert 2.5 < flat.astype(float).std() < 3.5


def test_bad_input() -> None:
    with pytest.raises(InvalidInput, match="no rng"):
        render_scene(PINHOLE, [], settings=RenderSettings(read_noise_dn=1.0))
    with pytest.raises(InvalidInput, match="background has shape"):
        render_scene(PINHOLE, [], background=np.zeros((10, 10), np.float32))
    with pytest.raises(InvalidInput, match="T_cam_"):
        Placement(
            make_texture(parse_target_spec("chessboard:9x6:0.02")),
            FramedTransform("base", "target", np.eye(4)),
        )
    with pytest.raises(InvalidInput, match=">= 0"):
        RenderSettings(blur_sigma_px=-1)


def test_raymap_is_exact_inverse() -> None:
    cam = CameraModel(PINHOLE.K, np.array([-0.3, 0.1, 0.001, 0.0, -0.02]), (64, 48))
    rays = RayMap.for_camera(cam)
    uv = cam.distort_normalized(np.column_stack([rays.x.ravel(), rays.y.ravel()]))
    u, v = np.meshgrid(np.arange(64.0), np.arange(48.0))
    assert np.abs(uv - np.column_stack([u.ravel(), v.ravel()])).max() < 1e-8


@pytest.mark.parametrize(
    "cam",
    [
        CameraModel(PINHOLE.K, np.array([-0.35, 0.15, 0.001, -0.0008, -0.03]), (640, 480)),
        CameraModel(
            np.array([[400.0, 0, 321.2], [0, 401.0, 238.9], [0, 0, 1]]),
            np.array([0.08, -0.02, 0.005, -0.001]),
            (640, 480),
            DistortionModel.FISHEYE,
        ),
    ],
)
def test_raymap_spline_grid_matches_exact(cam: CameraModel) -> None:
    """Large images interpolate an exact 4 px grid with bicubic splines: < 1e-4 px error."""
    exact = RayMap.for_camera(cam, step_px=1)
    grid = RayMap.for_camera(cam, step_px=4)
    err_px = max(
        float(np.abs(grid.x - exact.x).max()) * cam.fx,
        float(np.abs(grid.y - exact.y).max()) * cam.fy,
    )
    assert err_px < 1e-4
