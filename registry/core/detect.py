"""Target detection on a grey uint8 image: chessboard, ChArUco, ArUco grid board, single marker.

Every detector returns a :class:`Detection`: corner ids, image points (N, 2) px (OpenCV pixel
convention: the centre of pixel (0, 0) is (0, 0)) and the matching object points (N, 3) m in the
target frame of :mod:`registry.core.targets`. Nothing found is a detection with N = 0, never an
exception; a detection with fewer than ``min_corners`` corners is ``weak``.

Chessboard corner order: a chessboard detector cannot tell corner 0 from the last corner, so the
order can flip 180° between views. Here the order is made consistent: the grid is made
right-handed in the image (a board seen from its printed side) and corner 0 is put next to a
*black* corner square (the target frame's convention). With an even number of squares in total
(e.g. 8x6 squares) a 180° turn maps the board onto itself and no image can settle it; use an odd x
even square count (9x6 inner corners = 10x7 squares) or ChArUco.

Distortion: given the ``camera``, chessboard and ChArUco corners are refined (by the chosen
refinement) in locally undistorted patches (:mod:`registry.core.undistorted_refine`), where the
board's edges are straight. Refined in the distorted image, both refinements move every corner
towards the convex side of its bent edges: under barrel distortion the board's image grows by
~0.5e-4 (k1 = -0.35, ``bench_board_scale``) and X moves along the optical axis. Pass the camera
whenever the intrinsics are known (hand-eye, fiducial checks).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel
from registry.core.subpix import WindowMask, refine_quads, refine_saddles
from registry.core.targets import (
    ArucoGridSpec,
    ArucoSpec,
    CharucoSpec,
    ChessboardSpec,
    TargetSpec,
    aruco_dictionary,
    make_board,
)
from registry.core.undistorted_refine import ToPatch, refine_undistorted
from registry.errors import InvalidInput

__all__ = [
    "CornerRefinement",
    "Detection",
    "check_grey",
    "default_min_corners",
    "detect_markers",
    "detect_target",
]

log = logging.getLogger(__name__)

# What OpenCV's samples/cpp/calibration.cpp refines chessboard corners with.
_OPENCV_SAMPLE_SUBPIX = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.1)


@dataclass(frozen=True, eq=False)
class Detection:
    """Corners of one target found in one image.

    ``ids`` (N,) int, ``image_points`` (N, 2) px, ``object_points`` (N, 3) m in ``target``;
    rows correspond. ``min_corners`` is the threshold below which the view is ``weak``.
    """

    target: str
    ids: NDArray[np.int64]
    image_points: NDArray[np.float64]
    object_points: NDArray[np.float64]
    min_corners: int

    def __post_init__(self) -> None:
        n = len(self.ids)
        if self.image_points.shape != (n, 2) or self.object_points.shape != (n, 3):
            raise InvalidInput(
                f"detection arrays disagree: ids {self.ids.shape}, image_points "
                f"{self.image_points.shape}, object_points {self.object_points.shape}"
            )
        for a in (self.ids, self.image_points, self.object_points):
            a.setflags(write=False)

    @property
    def n(self) -> int:
        """Number of corners found."""
        return len(self.ids)

    @property
    def found(self) -> bool:
        """At least one corner was found."""
        return self.n > 0

    @property
    def weak(self) -> bool:
        """Too few corners to trust this view (fewer than ``min_corners``)."""
        return self.n < self.min_corners


def default_min_corners(spec: TargetSpec) -> int:
    """Corners below which a view is weak: all (chessboard), 10 (ChArUco), 2 markers, 4."""
    if isinstance(spec, ChessboardSpec):
        return spec.n_corners
    if isinstance(spec, CharucoSpec):
        return min(10, spec.n_corners)
    if isinstance(spec, ArucoGridSpec):
        return min(8, spec.n_corners)
    return 4


def check_grey(image: Any, name: str = "image") -> NDArray[np.uint8]:
    """Return ``image`` if it is a 2-D uint8 array (a grey frame), else raise InvalidInput."""
    if not isinstance(image, np.ndarray) or image.ndim != 2 or image.dtype != np.uint8:
        shape = getattr(image, "shape", None)
        dtype = getattr(image, "dtype", type(image).__name__)
        raise InvalidInput(f"{name} is {dtype} with shape {shape}, expected a 2-D uint8 grey image")
    if image.shape[0] < 8 or image.shape[1] < 8:
        raise InvalidInput(f"{name} is {image.shape[1]}x{image.shape[0]} px, too small")
    return image


def _empty(spec: TargetSpec, min_corners: int) -> Detection:
    return Detection(
        spec.to_string(),
        np.zeros(0, np.int64),
        np.zeros((0, 2)),
        np.zeros((0, 3)),
        min_corners,
    )


class CornerRefinement(StrEnum):
    """How chessboard and ChArUco corners are refined to sub-pixel.

    ``opencv`` (default): OpenCV's own pipeline, as published reference calibrations were made
    — ``cornerSubPix`` with an 11x11 half-window (OpenCV's calibration sample) for chessboards,
    the ``CharucoDetector``'s corners as they come for ChArUco. It reproduces the references in
    ../shared/data, and on rendered hand-eye data its corners give an X whose error matches the
    bundle adjustment's predicted covariance (``bench_handeye_rendered``).
    ``calwatch``: the saddle-point refinement of :mod:`registry.core.subpix`: lower corner noise
    (0.024 vs 0.037 px on the virtual cell's 640x480 renders) and a third of OpenCV's focal
    length error for ChArUco intrinsics (0.040 % vs 0.116 %, ``bench_corner_refinement``), but
    on ChArUco boards with narrow marker margins (18 of 25 mm, 22 of 30 mm) its masked window is
    small and its corners are 2-4x noisier than OpenCV's (``bench_board_scale``).
    Both fit straight edges: refined in the distorted image they grow a chessboard's image
    under barrel distortion (edges bent to their convex side; +0.5e-4 with cornerSubPix at
    k1 = -0.35, +0.3e-4 with the saddles, 0 without distortion), and the saddles shrink a
    narrow-margin ChArUco board's by ~1e-3 there. Give ``detect_target`` the camera to refine
    in locally undistorted patches instead (:mod:`.undistorted_refine`).
    """

    CALWATCH = "calwatch"
    OPENCV = "opencv"


def detect_target(
    image: NDArray[np.uint8],
    spec: TargetSpec,
    *,
    min_corners: int | None = None,
    refinement: CornerRefinement = CornerRefinement.OPENCV,
    camera: CameraModel | None = None,
) -> Detection:
    """Detect ``spec`` in a grey uint8 image (H, W); see the module docstring.

    ``camera``: the intrinsics of the image, when known; chessboard and ChArUco corners are then
    refined in locally undistorted patches (no distortion bias). Its image size must match."""
    img = check_grey(image)
    mc = default_min_corners(spec) if min_corners is None else int(min_corners)
    if camera is not None and camera.image_size != (img.shape[1], img.shape[0]):
        raise InvalidInput(
            f"image is {img.shape[1]}x{img.shape[0]} px but the camera's intrinsics are for "
            f"{camera.width}x{camera.height}"
        )
    if isinstance(spec, ChessboardSpec):
        return _detect_chessboard(img, spec, mc, refinement, camera)
    if isinstance(spec, CharucoSpec):
        return _detect_charuco(img, spec, mc, refinement, camera)
    if isinstance(spec, ArucoGridSpec):
        return _detect_grid(img, spec, mc)
    return _detect_single(img, spec, mc)


# -- chessboard ------------------------------------------------------------------------------
def _square_mean(img: NDArray[np.uint8], quad: NDArray[np.float64]) -> float:
    """Mean intensity of a small disc at the centre of a square given by its 4 corners."""
    c = quad.mean(axis=0)
    r = max(1.0, 0.2 * float(np.min(np.linalg.norm(quad - c, axis=1))))
    x0, x1 = int(np.floor(c[0] - r)), int(np.ceil(c[0] + r)) + 1
    y0, y1 = int(np.floor(c[1] - r)), int(np.ceil(c[1] + r)) + 1
    h, w = img.shape
    patch = img[max(y0, 0) : min(y1, h), max(x0, 0) : min(x1, w)]
    return float(patch.mean()) if patch.size else float("nan")


def _fix_chessboard_order(
    img: NDArray[np.uint8], corners: NDArray[np.float64], cols: int, rows: int
) -> NDArray[np.float64]:
    """Reorder (rows*cols, 2) corners: right-handed grid, corner 0 beside a black square."""
    g = corners.reshape(rows, cols, 2)
    a = g[0, 1] - g[0, 0]
    b = g[1, 0] - g[0, 0]
    if a[0] * b[1] - a[1] * b[0] < 0:  # mirrored labelling: take the rows the other way
        g = g[::-1]
    first = _square_mean(img, np.array([g[0, 0], g[0, 1], g[1, 1], g[1, 0]]))
    second = _square_mean(img, np.array([g[0, 1], g[0, 2], g[1, 2], g[1, 1]]))
    if first > second:  # corner 0 must sit at a black square: turn the labelling 180°
        g = g[::-1, ::-1]
    return np.ascontiguousarray(g.reshape(-1, 2))


def _corner_spacing(corners: NDArray[np.float64], cols: int, rows: int) -> NDArray[np.float64]:
    """Distance (rows*cols,) px from each grid corner to its nearest grid neighbour."""
    g = corners.reshape(rows, cols, 2)
    d = np.full((rows, cols), np.inf)
    dx = np.linalg.norm(np.diff(g, axis=1), axis=2)
    dy = np.linalg.norm(np.diff(g, axis=0), axis=2)
    d[:, :-1] = np.minimum(d[:, :-1], dx)
    d[:, 1:] = np.minimum(d[:, 1:], dx)
    d[:-1, :] = np.minimum(d[:-1, :], dy)
    d[1:, :] = np.minimum(d[1:, :], dy)
    return d.ravel()


def _refine_x_corners(
    img: NDArray[np.uint8],
    uv: NDArray[np.float64],
    free_px: NDArray[np.float64],
    keep: WindowMask | None = None,
) -> NDArray[np.float64]:
    """Saddle refinement with a window that stays ``free_px`` clear of other edges."""
    radius = np.clip(free_px, 1.5, 8.0)
    sigma = float(np.clip(np.median(radius) / 4.0, 0.7, 2.0))
    return refine_saddles(img, uv, radius, sigma_px=sigma, keep=keep)


def _charuco_mask(
    spec: CharucoSpec,
    ids: NDArray[np.int64],
    uv: NDArray[np.float64],
    sigma_px: float,
    to_frame: ToPatch | None = None,
) -> tuple[WindowMask, NDArray[np.float64]]:
    """Window mask hiding the markers around each ChArUco corner, and the usable radius px.

    A local homography (board -> image, from the 8 nearest detected corners) maps window pixels
    to board coordinates; pixels where both |dx| and |dy| from the corner exceed the marker
    margin (less a guard band for the smoothing) are dropped. The mask is point-symmetric about
    the corner, like the X-corner itself, so it does not bias the estimate. ``to_frame(i, uv)``
    maps image points into the coordinates corner i is refined in (default: the image's).
    """
    P = spec.object_points()[ids][:, :2]
    n = len(ids)
    Hinv = np.tile(np.eye(3), (n, 1, 1))
    scale = np.zeros(n)  # board metres per pixel near the corner
    okH = np.zeros(n, bool)
    for i in range(n):
        near = np.argsort(np.linalg.norm(P - P[i], axis=1))[: min(9, n)]
        if len(near) < 5:
            continue
        pts = uv[near] if to_frame is None else to_frame(i, uv[near])
        H, _ = cv2.findHomography(P[near], pts, 0)
        if H is None:
            continue
        Hinv[i] = np.linalg.inv(H)
        okH[i] = True
        d = np.linalg.norm(pts[1:] - pts[0], axis=1)
        D = np.linalg.norm(P[near[1:]] - P[i], axis=1)
        scale[i] = float(np.median(D / np.maximum(d, 1e-9)))
    margin = (spec.square_m - spec.marker_m) / 2

    def keep(idx: NDArray[np.int64], U: NDArray[np.float64], V: NDArray[np.float64]) -> Any:
        Hi = Hinv[idx]
        den = Hi[:, 2, 0:1] * U + Hi[:, 2, 1:2] * V + Hi[:, 2, 2:3]
        X = (Hi[:, 0, 0:1] * U + Hi[:, 0, 1:2] * V + Hi[:, 0, 2:3]) / den - P[idx, 0:1]
        Y = (Hi[:, 1, 0:1] * U + Hi[:, 1, 1:2] * V + Hi[:, 1, 2:3]) / den - P[idx, 1:2]
        guard = margin - (1.5 + 2.5 * sigma_px) * scale[idx, None]
        return (np.minimum(np.abs(X), np.abs(Y)) < guard) | ~okH[idx, None]

    radius_px = np.where(okH, 0.4 * spec.square_m / np.maximum(scale, 1e-12), 0.0)
    return keep, radius_px


def _subpix_patches(win: int, criteria: tuple[int, int, float]) -> Any:
    """A patch refiner running ``cv2.cornerSubPix`` with half-window ``win``."""

    def run(f: NDArray[np.float32], starts: NDArray[np.float64], _: ToPatch) -> Any:
        got = cv2.cornerSubPix(
            f, starts.astype(np.float32).reshape(-1, 1, 2), (win, win), (-1, -1), criteria
        )
        return np.asarray(got, dtype=np.float64).reshape(-1, 2)

    return run


def _saddle_patches(radius: NDArray[np.float64], sigma: float) -> Any:
    """A patch refiner running :func:`refine_saddles` with per-corner window ``radius``."""

    def run(f: NDArray[np.float32], starts: NDArray[np.float64], _: ToPatch) -> Any:
        return refine_saddles(f, starts, radius, sigma_px=sigma)

    return run


def _detect_chessboard(
    img: NDArray[np.uint8],
    spec: ChessboardSpec,
    mc: int,
    refinement: CornerRefinement,
    camera: CameraModel | None = None,
) -> Detection:
    size = (spec.cols, spec.rows)
    flags = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
    ok, corners = cv2.findChessboardCornersSB(img, size, flags=flags)
    if not ok:
        classic = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        ok, corners = cv2.findChessboardCorners(img, size, flags=classic)
        if not ok:
            return _empty(spec, mc)
        log.debug("chessboard found by the classic detector (SB failed)")
    uv = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
    if camera is not None:
        if refinement is CornerRefinement.OPENCV:
            refiner = _subpix_patches(11, _OPENCV_SAMPLE_SUBPIX)
            uv = refine_undistorted(img, uv, camera, refiner, 14)
        else:
            radius = np.clip(0.3 * _corner_spacing(uv, spec.cols, spec.rows), 1.5, 8.0)
            sigma = float(np.clip(np.median(radius) / 4.0, 0.7, 2.0))
            uv = refine_undistorted(img, uv, camera, _saddle_patches(radius, sigma), 18)
    elif refinement is CornerRefinement.OPENCV:
        refined = cv2.cornerSubPix(
            img, uv.astype(np.float32).reshape(-1, 1, 2), (11, 11), (-1, -1), _OPENCV_SAMPLE_SUBPIX
        )
        uv = np.asarray(refined, dtype=np.float64).reshape(-1, 2)
    else:
        spacing = _corner_spacing(uv, spec.cols, spec.rows)
        uv = _refine_x_corners(img, uv, 0.3 * spacing)
    uv = _fix_chessboard_order(img, uv, spec.cols, spec.rows)
    ids = np.arange(spec.n_corners, dtype=np.int64)
    return Detection(spec.to_string(), ids, uv, spec.object_points(), mc)


# -- markers ---------------------------------------------------------------------------------
def _detector_params(subpix: bool) -> Any:
    p = cv2.aruco.DetectorParameters()
    if subpix:
        p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        p.cornerRefinementWinSize = 4
        p.cornerRefinementMaxIterations = 100
        p.cornerRefinementMinAccuracy = 1e-3
    return p


def detect_markers(
    image: NDArray[np.uint8], dictionary: str | Any, *, refine_subpix: bool = True
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """All markers of ``dictionary`` (a DICT_ name or a cv2.aruco.Dictionary) in a grey image.

    Returns ids (M,) and corners (M, 4, 2) px (TL, TR, BR, BL of each marker), sorted by id.
    With ``refine_subpix`` the corners are OpenCV's SUBPIX corners refined again by fitting the
    marker's outer edges (:func:`registry.core.subpix.refine_quads`); without it they are
    OpenCV's unrefined contour corners.
    """
    img = check_grey(image)
    d = aruco_dictionary(dictionary) if isinstance(dictionary, str) else dictionary
    params = _detector_params(refine_subpix)
    corners, ids, _ = cv2.aruco.ArucoDetector(d, params).detectMarkers(img)
    if ids is None or len(ids) == 0:
        return np.zeros(0, np.int64), np.zeros((0, 4, 2))
    ids_a = np.asarray(ids, dtype=np.int64).ravel()
    C = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
    if refine_subpix:
        C = refine_quads(img, C, int(d.markerSize) + 2)
    order = np.argsort(ids_a, kind="stable")
    return ids_a[order], C[order]


def _opencv_charuco_windows(
    uv: NDArray[np.float64], marker_corners: NDArray[np.float64]
) -> NDArray[np.int64]:
    """OpenCV's ChArUco sub-pixel half-window per corner: the distance to the nearest detected
    marker corner less 2 px, clipped to 1..10 (``_getMaximumSubPixWindowSizes``)."""
    M = marker_corners.reshape(-1, 2)
    d = np.linalg.norm(uv[:, None, :] - M[None, :, :], axis=2).min(axis=1)
    return np.asarray(np.clip((d - 2).astype(np.int64), 1, 10), dtype=np.int64)


def _detect_charuco(
    img: NDArray[np.uint8],
    spec: CharucoSpec,
    mc: int,
    refinement: CornerRefinement,
    camera: CameraModel | None = None,
) -> Detection:
    board = make_board(spec)
    if refinement is CornerRefinement.OPENCV:  # OpenCV's defaults, as its tutorials use them
        detector = cv2.aruco.CharucoDetector(board)
    else:
        params = _detector_params(True)
        detector = cv2.aruco.CharucoDetector(board, cv2.aruco.CharucoParameters(), params)
    ch_corners, ch_ids, m_corners, _ = detector.detectBoard(img)
    if ch_ids is None or len(ch_ids) == 0:
        return _empty(spec, mc)
    _, img_pts = board.matchImagePoints(ch_corners, ch_ids)
    ids = np.asarray(ch_ids, dtype=np.int64).ravel()
    uv = np.asarray(img_pts, dtype=np.float64).reshape(-1, 2)
    M = np.asarray(m_corners, dtype=np.float64).reshape(-1, 4, 2)
    if refinement is CornerRefinement.OPENCV:
        if camera is not None:  # OpenCV's own refinement, in undistorted patches
            p = detector.getDetectorParameters()
            crit = (
                cv2.TERM_CRITERIA_MAX_ITER | cv2.TERM_CRITERIA_EPS,
                int(p.cornerRefinementMaxIterations),
                float(p.cornerRefinementMinAccuracy),
            )
            wins = _opencv_charuco_windows(uv, M)
            for win in np.unique(wins):
                sel = wins == win
                refiner = _subpix_patches(int(win), crit)
                uv[sel] = refine_undistorted(img, uv[sel], camera, refiner, int(win) + 4)
        order = np.argsort(ids)
        return Detection(
            spec.to_string(), ids[order], uv[order], spec.object_points()[ids[order]], mc
        )
    # The saddle window must not see the markers: mask them (or stay inside their margin).
    side_px = float(np.median(np.linalg.norm(M - np.roll(M, 1, axis=1), axis=2)))
    margin_px = side_px / spec.marker_m * (spec.square_m - spec.marker_m) / 2
    fallback = np.full(len(uv), (margin_px - 1.0) / 1.5)
    image_uv = uv.copy()

    def saddles(
        f: NDArray[np.generic], starts: NDArray[np.float64], to_frame: ToPatch | None
    ) -> NDArray[np.float64]:
        keep, radius = _charuco_mask(spec, ids, image_uv, 1.0, to_frame)
        free = np.where(radius > 0, np.minimum(radius, 8.0), fallback)
        return refine_saddles(f, starts, np.clip(free, 1.5, 8.0), sigma_px=1.0, keep=keep)

    if camera is None:
        uv = saddles(img, uv, None)
    else:
        uv = refine_undistorted(img, uv, camera, saddles, 18)
    order = np.argsort(ids)
    ids, uv = ids[order], uv[order]
    return Detection(spec.to_string(), ids, uv, spec.object_points()[ids], mc)


def _detect_grid(img: NDArray[np.uint8], spec: ArucoGridSpec, mc: int) -> Detection:
    ids_m, C = detect_markers(img, spec.dictionary)
    keep = (ids_m >= spec.first_id) & (ids_m < spec.first_id + spec.cols * spec.rows)
    ids_m, C = ids_m[keep], C[keep]
    # A marker id seen twice is a false detection of one of them: drop both.
    uniq, counts = np.unique(ids_m, return_counts=True)
    single = np.isin(ids_m, uniq[counts == 1])
    ids_m, C = ids_m[single], C[single]
    if len(ids_m) == 0:
        return _empty(spec, mc)
    board = make_board(spec)
    _, img_pts = board.matchImagePoints(
        [c.reshape(1, 4, 2).astype(np.float32) for c in C], ids_m.astype(np.int32)
    )
    uv = np.asarray(img_pts, dtype=np.float64).reshape(-1, 2)
    ids = (4 * ids_m[:, None] + np.arange(4)[None, :]).ravel()
    rows = 4 * (ids_m[:, None] - spec.first_id) + np.arange(4)[None, :]
    P = spec.object_points()[rows.ravel()]
    return Detection(spec.to_string(), ids, uv, P, mc)


def _detect_single(img: NDArray[np.uint8], spec: ArucoSpec, mc: int) -> Detection:
    ids_m, C = detect_markers(img, spec.dictionary)
    hit = np.flatnonzero(ids_m == spec.marker_id)
    if len(hit) != 1:  # absent, or ambiguous (two markers with this id): not found
        return _empty(spec, mc)
    uv = C[hit[0]]
    return Detection(spec.to_string(), np.arange(4, dtype=np.int64), uv, spec.object_points(), mc)
