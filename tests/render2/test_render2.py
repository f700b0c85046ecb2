"""The second renderer is right: its lens model is OpenCV's, its board is OpenCV's, its images put
the corners where the camera projects them, its KUKA rows read back through calwatch's preset.

Validation against ground truth: noise-free renders (PSF sigma 0.7 px) of the 9x6 ChArUco
board through each camera, corners found by OpenCV (``CharucoDetector``, then ``cornerSubPix``
in locally undistorted patches: ``detect_target(..., camera=...)``) against the projection of
the true 3-D corners, 4 views per camera (160 corners). Measured: mean offset (-0.0004,
-0.0019) px and RMS 0.051 px for radtan-5 k1 = -0.35; (0.0016, -0.0021) px, 0.047 px for the
8-coefficient rational lens; (-0.012, -0.004) px, 0.117 px for the fisheye (smaller squares
towards its edge). The RMS is the detector's (OpenCV's small ChArUco windows on this board's
3.5 mm marker margins), not the renderer's: monitor.sim renders of the same views give the
same per-corner errors (``bench_board_scale`` prints both).
"""

from __future__ import annotations

import numpy as np
import pytest

from registry.core.detect import detect_target
from registry.core.poses import PoseFormat, poses_from_rows
from registry.core.targets import CharucoSpec, make_board, parse_target_spec
from tests.render2.board import Board
from tests.render2.dataset import BOARD, sample_rays
from tests.render2.lens import CAMERAS, Lens, camera_named
from tests.render2.raster import render_radiance, sheared_grid
from tests.render2.rig import kuka_rows, make_cell
from tests.render2.sensor import Sensor, expose, psf_kernel
from tests.render2.views import random_view

MEAN_PX = 0.02
RMS_PX = {"strong": 0.08, "rational": 0.08, "fisheye": 0.15}


@pytest.mark.parametrize("name", sorted(CAMERAS))
def test_lens_is_opencvs_projection_and_its_exact_inverse(name: str) -> None:
    cam = CAMERAS[name]
    lens = Lens.of(cam)
    rng = np.random.default_rng(1)
    w, h = cam.image_size
    uv = np.column_stack([rng.uniform(0, w - 1, 500), rng.uniform(0, h - 1, 500)])
    x, y = lens.rays(uv[:, 0], uv[:, 1])
    back = cam.distort_normalized(np.column_stack([x, y]))  # OpenCV's projectPoints
    assert np.abs(back - uv).max() < 1e-8
    ours = np.column_stack(lens.pixels(x, y))
    assert np.abs(ours - uv).max() < 1e-9


BOARDS = [BOARD, "charuco:5x7:0.03:0.021:DICT_5X5_100", "charuco:6x6:0.02:0.015:DICT_4X4_50"]


@pytest.mark.parametrize("text", BOARDS)
def test_board_layout_is_opencvs(text: str) -> None:
    """Our layout rules (legacy pattern included) give OpenCV's own board image."""
    spec = parse_target_spec(text)
    assert isinstance(spec, CharucoSpec)
    ppm = 2000.0  # px per metre: 25 mm squares are 50 px, every edge on a pixel boundary
    board = Board(spec)
    size = (
        round(spec.squares_x * spec.square_m * ppm),
        round(spec.squares_y * spec.square_m * ppm),
    )
    ref = make_board(spec).generateImage(size, marginSize=0, borderBits=1)
    v, u = np.mgrid[0 : ref.shape[0], 0 : ref.shape[1]]
    alb, on = board.albedo((u + 0.5) / ppm, (v + 0.5) / ppm)
    ours = np.where(alb > 0.5, 255, 0)
    assert on.all()
    assert np.mean(ours != ref) < 1e-3, f"{np.mean(ours != ref):.4f} of the pixels differ"


def test_sheared_grid_is_centred_and_point_symmetric() -> None:
    du, dv = sheared_grid(5)
    assert len(np.unique(np.round(du, 12))) == 25 and len(np.unique(np.round(dv, 12))) == 25
    assert abs(du.mean()) < 1e-15 and abs(dv.mean()) < 1e-15
    pairs = {(round(a, 12), round(b, 12)) for a, b in zip(du, dv, strict=True)}
    assert all((round(-a, 12), round(-b, 12)) in pairs for a, b in pairs)


def test_psf_blurs_without_shifting() -> None:
    k = psf_kernel(0.7, 0.6)
    assert k is not None
    assert abs(k.sum() - 1) < 1e-12
    assert np.allclose(k, k[::-1, ::-1])
    c = np.arange(k.shape[0]) - k.shape[0] // 2
    assert abs((k.sum(axis=0) * c).sum()) < 1e-12


def test_sensor_noise_is_shot_plus_read() -> None:
    s = Sensor(full_well_e=4000.0, read_noise_e=10.0, dn_per_e=0.05)
    img = expose(np.full((200, 200), 0.5), s, np.random.default_rng(2))
    expected_dn = np.sqrt(0.5 * 4000.0 + 10.0**2) * 0.05  # sqrt(signal + read^2) e-, in DN
    assert abs(img.std() / expected_dn - 1) < 0.1
    assert abs(img.mean() - (s.offset_dn + 0.5 * 4000.0 * 0.05)) < 0.5


@pytest.mark.parametrize("name", ["strong", "rational", "fisheye"])
def test_rendered_corners_are_where_the_camera_projects_them(name: str) -> None:
    cam = camera_named(name)
    spec = parse_target_spec(BOARD)
    assert isinstance(spec, CharucoSpec)
    board = Board(spec)
    rays = sample_rays(name, 4)
    rng = np.random.default_rng(21)
    errors = []
    for _ in range(4):
        T = random_view(cam, board, rng, 32.0 if name != "fisheye" else 28.0, max_tilt_deg=30.0)
        img = expose(render_radiance(rays, board, T), Sensor(sigma_px=0.7), None)
        det = detect_target(img, spec, camera=cam)
        assert det.n >= 30, f"{name}: {det.n} corners"
        errors.append(det.image_points - cam.project(det.object_points @ T[:3, :3].T + T[:3, 3]))
    E = np.vstack(errors)
    mean = np.abs(E.mean(axis=0))
    rms = float(np.sqrt((E**2).sum(axis=1).mean()))
    assert mean.max() < MEAN_PX and rms < RMS_PX[name], f"{name}: mean {mean} px, RMS {rms:.3f} px"


def test_kuka_rows_read_back_through_calwatchs_preset() -> None:
    cam = camera_named("strong")
    spec = parse_target_spec(BOARD)
    assert isinstance(spec, CharucoSpec)
    cell = make_cell(cam, Board(spec), np.random.default_rng(4), n_views=6)
    back = np.array(poses_from_rows(kuka_rows(cell.T_base_flange), PoseFormat.from_name("kuka")))
    assert np.abs(back[:, :3, 3] - cell.T_base_flange[:, :3, 3]).max() < 1e-6
    assert np.abs(back[:, :3, :3] - cell.T_base_flange[:, :3, :3]).max() < 1e-6
    # and the cell is consistent: the board is where every view says it is
    for T_cam_board, T_base_flange in zip(cell.T_cam_board, cell.T_base_flange, strict=True):
        T_base_board = T_base_flange @ cell.X @ T_cam_board
        assert np.abs(T_base_board - cell.T_base_board).max() < 1e-9
