"""Corner refinement in locally undistorted patches: straight edges, so no distortion bias.

Gradient-orthogonality refiners (``cv2.cornerSubPix``, :func:`registry.core.subpix.refine_saddles`)
assume the edges through a corner are straight across their window. Lens distortion bends them:
on an edge of curvature ``kappa`` (px^-1) the tangent lines the estimator fits miss the corner by
``kappa * s^2 / 2`` at distance ``s``, all on the edge's convex side, so the estimate moves that
way by about ``kappa * <s^2> / 2``. Barrel distortion bows every line away from the distortion
centre, so every corner moves outwards, roughly in proportion to its radius: the board's image
grows, PnP puts the board too close and X moves along the optical axis. Measured on exact
renders (``bench_board_scale``, strong radtan k1 = -0.35, 9x6 chessboard, 16 views): +0.42 to
+0.57e-4 in scale with ``cornerSubPix`` (11 px half-window) at 32 px squares, +1.6e-4 at 20 px,
+0.31 to +0.36e-4 with the saddle refinement; in these patches -0.16 to +0.07e-4; through a
pinhole camera 0 within 0.15e-4 either way. OpenCV's ChArUco windows are small (the
distance to the nearest marker corner less 2 px), so its distortion share is smaller.

The cure here: resample a small patch around each corner through the lens model into a
*locally rectified* grid — pixel ``q`` of the patch is the ray ``x0 + A^-1 (q - c)``, with ``x0``
the corner's undistorted normalised coordinates and ``A`` the lens's 2x2 Jacobian there (px per
normalised unit), so the patch has the image's own resolution and orientation but a pinhole's
straight lines — refine there, and map the result back through the lens.

Shapes: ``uv`` (N, 2) px (OpenCV convention: the centre of pixel (0, 0) is (0, 0)).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel

__all__ = ["PatchRefiner", "ToPatch", "refine_undistorted"]

Arr = NDArray[np.float64]

ToPatch = Callable[[int, Arr], Arr]
"""``to_patch(i, uv)``: image points (K, 2) px in the stacked coordinates of corner i's patch."""

PatchRefiner = Callable[[NDArray[np.float32], Arr, ToPatch], Arr]
"""``refine(patches, starts, to_patch)``: refine corners ``starts`` (N, 2) px in an image made of
the patches stacked vertically (float32, (N * P, P)), corner i in patch i."""

_H = 1e-6


def _lens_jacobian(camera: CameraModel, xy: Arr) -> NDArray[np.float64]:
    """(N, 2, 2) d(uv)/d(xy) at undistorted normalised points ``xy`` (N, 2), central differences."""
    J = np.empty((len(xy), 2, 2))
    for k in range(2):
        d = np.zeros(2)
        d[k] = _H
        J[:, :, k] = (camera.distort_normalized(xy + d) - camera.distort_normalized(xy - d)) / (
            2 * _H
        )
    return J


def _keys(t: Arr) -> tuple[Arr, Arr, Arr, Arr]:
    """Keys' cubic convolution weights (a = -0.5) of the 4 taps at offsets -1, 0, 1, 2."""
    a = -0.5
    t2, t3 = t * t, t * t * t
    w0 = a * (t3 - 2 * t2 + t)
    w1 = (a + 2) * t3 - (a + 3) * t2 + 1
    w2 = -(a + 2) * t3 + (2 * a + 3) * t2 - a * t
    w3 = -a * (t3 - t2)
    return w0, w1, w2, w3


def _cubic(f: Arr, x: Arr, y: Arr) -> Arr:
    """Bicubic (Keys) samples of image ``f`` (H, W) at exact positions ``x, y`` px (edge clamped).

    Not ``cv2.remap``: it rounds positions to 1/32 px, which shows as 0.01-0.03 px corner noise.
    """
    h, w = f.shape
    x0 = np.floor(x)
    y0 = np.floor(y)
    wx = _keys(x - x0)
    wy = _keys(y - y0)
    xi = x0.astype(np.int64)
    yi = y0.astype(np.int64)
    out = np.zeros(x.shape)
    for j in range(4):
        rows = np.clip(yi + j - 1, 0, h - 1)
        acc = np.zeros(x.shape)
        for i in range(4):
            acc += wx[i] * f[rows, np.clip(xi + i - 1, 0, w - 1)]
        out += wy[j] * acc
    return out


def refine_undistorted(
    image: NDArray[np.generic],
    uv: Arr,
    camera: CameraModel,
    refine: PatchRefiner,
    half_px: int,
) -> Arr:
    """Refine corners ``uv`` (N, 2) px in locally rectified patches of half-size ``half_px``.

    ``refine`` runs on the stacked patches (bicubic resampling of the image, exact positions)
    starting from each
    patch's centre; its results are mapped back to image pixels through ``camera``. A corner
    whose refined position leaves its patch keeps its input position.
    """
    q = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    n = len(q)
    if n == 0:
        return q.copy()
    xy0 = camera.undistort_points(q)
    J = _lens_jacobian(camera, xy0)
    Jinv = np.linalg.inv(J)
    P = 2 * half_px + 1
    d = np.arange(P, dtype=np.float64) - half_px
    DX, DY = np.meshgrid(d, d)  # (P, P) patch offsets, px
    off = np.stack([DX.ravel(), DY.ravel()], axis=1)  # (P*P, 2)
    rays = xy0[:, None, :] + np.einsum("nij,kj->nki", Jinv, off)  # (N, P*P, 2)
    src = camera.distort_normalized(rays.reshape(-1, 2)).reshape(n * P, P, 2)
    patches = _cubic(np.asarray(image, dtype=np.float64), src[..., 0], src[..., 1])
    base = np.column_stack([np.zeros(n), P * np.arange(n, dtype=np.float64)])
    starts = base + half_px

    def to_patch(i: int, pts: Arr) -> Arr:
        xy = camera.undistort_points(pts)
        return np.asarray(half_px + (xy - xy0[i]) @ J[i].T + base[i], dtype=np.float64)

    got = refine(np.asarray(patches, dtype=np.float32), starts, to_patch)
    local = got - base
    inside = np.all(np.abs(local - half_px) < half_px - 1, axis=1)
    xy = xy0 + np.einsum("nij,nj->ni", Jinv, local - half_px)
    out = q.copy()
    if inside.any():
        out[inside] = camera.distort_normalized(xy[inside])
    return out
