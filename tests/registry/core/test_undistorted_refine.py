"""Corner refinement under lens distortion keeps the board's image scale (no distortion bias).

Both refinements fit straight edges through a corner; distortion bends them and moves the
estimate to the edges' convex side, under barrel distortion away from the image centre: the
board's image grows, PnP puts it too close, X moves along the optical axis. Measured on exact
renders of the independent renderer (tests/render2, strong radtan k1 = -0.35, noise-free, PSF
sigma 0.8 px, a 9x6 chessboard at ~30 px squares, these 24 views; ChArUco in
``bench_board_scale``): refined in the distorted image the board grows by +0.66e-4 +- 0.07
(cornerSubPix) and +0.38e-4 +- 0.05 (saddles); refined in locally undistorted patches
(``detect_target(..., camera=...)``) by +0.08e-4 +- 0.08 and +0.02e-4 +- 0.06. Without
distortion (the same board through the ``pinhole`` camera) both are 0 within 0.1e-4.

Threshold 0.2e-4: at 0.5 m a scale error of 0.2e-4 moves the board by 10 um along the optical
axis, under a fifth of the median translation error of X at the lowest robot noise of the
benchmarks (0.06-0.07 mm), so it costs under 2 % in quadrature; the distorted-image estimates
fail it by 3.6 and 6 standard errors (checked: with ``camera`` ignored both tests fail).
"""

from __future__ import annotations

import numpy as np
import pytest

from registry.core.detect import CornerRefinement, detect_target
from registry.core.targets import CharucoSpec, ChessboardSpec, parse_target_spec
from tests.render2.board import Board
from tests.render2.dataset import BOARD, sample_rays
from tests.render2.lens import camera_named
from tests.render2.raster import render_radiance
from tests.render2.sensor import Sensor, expose
from tests.render2.views import random_view

SCALE_LIMIT = 0.2e-4
N_VIEWS = 24
CAMERA = "strong"
CHESS = "chessboard:9x6:0.02"


def _scale(truth: np.ndarray, err: np.ndarray) -> float:
    c = truth - truth.mean(axis=0)
    e = err - err.mean(axis=0)
    return float((c * e).sum() / (c * c).sum())


@pytest.fixture(scope="module")
def renders() -> list[tuple[np.ndarray, np.ndarray]]:
    cam = camera_named(CAMERA)
    spec = parse_target_spec(CHESS)
    assert isinstance(spec, ChessboardSpec)
    board = Board(spec)
    rays = sample_rays(CAMERA, 4)
    rng = np.random.default_rng(11)
    out = []
    for _ in range(N_VIEWS):
        T = random_view(cam, board, rng, 30.0, max_tilt_deg=30.0)
        out.append((expose(render_radiance(rays, board, T), Sensor(sigma_px=0.8), None), T))
    return out


def _scales(
    renders: list[tuple[np.ndarray, np.ndarray]], undistorted: bool, ref: CornerRefinement
) -> np.ndarray:
    cam = camera_named(CAMERA)
    spec = parse_target_spec(CHESS)
    s = []
    for img, T in renders:
        det = detect_target(img, spec, refinement=ref, camera=cam if undistorted else None)
        assert det.n == spec.n_corners
        truth = cam.project(det.object_points @ T[:3, :3].T + T[:3, 3])
        s.append(_scale(truth, det.image_points - truth))
    return np.array(s)


@pytest.mark.slow
@pytest.mark.parametrize("ref", list(CornerRefinement))
def test_undistorted_refinement_keeps_the_board_scale(
    renders: list[tuple[np.ndarray, np.ndarray]], ref: CornerRefinement
) -> None:
    s = _scales(renders, True, ref)
    se = s.std(ddof=1) / np.sqrt(len(s))
    assert abs(s.mean()) < SCALE_LIMIT, f"scale bias {s.mean():.2e} +- {se:.1e}"


@pytest.mark.slow
@pytest.mark.parametrize("ref", list(CornerRefinement))
def test_refinement_in_the_distorted_image_grows_the_board(
    renders: list[tuple[np.ndarray, np.ndarray]], ref: CornerRefinement
) -> None:
    """Guard: the views are distorted enough to show the bias the fix removes."""
    s = _scales(renders, False, ref)
    assert s.mean() > SCALE_LIMIT, f"scale {s.mean():.2e}"


def test_undistorted_refinement_keeps_corner_accuracy() -> None:
    """Same RMS corner error as refining in the image, on a fisheye view (any lens model)."""
    cam = camera_named("fisheye")
    spec = parse_target_spec(BOARD)
    assert isinstance(spec, CharucoSpec)
    board = Board(spec)
    rays = sample_rays("fisheye", 4)
    T = random_view(cam, board, np.random.default_rng(5), 30.0, max_tilt_deg=25.0)
    img = expose(render_radiance(rays, board, T), Sensor(sigma_px=0.8), None)
    for ref in CornerRefinement:
        rms = []
        for c in (None, cam):
            det = detect_target(img, spec, refinement=ref, camera=c)
            truth = cam.project(det.object_points @ T[:3, :3].T + T[:3, 3])
            rms.append(float(np.sqrt(((det.image_points - truth) ** 2).sum(axis=1).mean())))
        assert rms[1] <= 1.2 * rms[0] + 0.01, f"{ref.value}: {rms}"
