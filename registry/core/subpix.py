"""Sub-pixel refinement of corners, more accurate than OpenCV's ``cornerSubPix``.

``cv2.cornerSubPix`` (OpenCV 5.1) carries a sub-pixel-phase-dependent bias of up to ~0.1 px on
sharp, well-sampled corners (measured on analytic box-filtered chessboard images; see
``tests/registry/core/test_subpix.py``), which is too much for a calibration registry. Two
refinements replace it here:

- :func:`refine_saddles` for X-corners (chessboard and ChArUco corners): the Förstner
  gradient-orthogonality estimator on a lightly smoothed copy of the image, with gradients taken
  at pixel centres (no resampling) and a smooth Gaussian window; an X-corner is point-symmetric,
  so the estimate is unbiased up to sampling, which the smoothing suppresses.
- :func:`refine_quads` for marker outlines (L-corners, where Förstner is biased towards the
  inside of the rounded corner): sub-pixel edge points along each side, a quadratic curve per
  side (which absorbs lens distortion over the side), corners at the intersections of adjacent
  curves.

Pixel convention (OpenCV): the centre of pixel (u, v) is at (u, v). Arrays are px.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["WindowMask", "refine_quads", "refine_saddles", "smooth"]

Arr = NDArray[np.float64]


def smooth(image: NDArray[np.generic], sigma_px: float) -> NDArray[np.float32]:
    """Float32 copy of a grey image, Gaussian-smoothed with ``sigma_px`` (0: none)."""
    f = np.asarray(image, dtype=np.float32)
    return np.asarray(cv2.GaussianBlur(f, (0, 0), sigma_px)) if sigma_px > 0 else f


def _bilinear(f: NDArray[np.float32], x: Arr, y: Arr) -> Arr:
    h, w = f.shape
    x0 = np.clip(np.floor(x).astype(np.int64), 0, w - 2)
    y0 = np.clip(np.floor(y).astype(np.int64), 0, h - 2)
    fx = np.clip(x - x0, 0.0, 1.0)
    fy = np.clip(y - y0, 0.0, 1.0)
    a = f[y0, x0].astype(np.float64)
    b = f[y0, x0 + 1].astype(np.float64)
    c = f[y0 + 1, x0].astype(np.float64)
    d = f[y0 + 1, x0 + 1].astype(np.float64)
    return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy


WindowMask = Callable[[NDArray[np.int64], Arr, Arr], NDArray[np.bool_]]
"""``keep(idx, U, V)``: which window pixels (k, P) of corners ``idx`` (k,) may be used."""


def refine_saddles(
    image: NDArray[np.generic],
    uv: Arr,
    radius_px: float | Arr,
    *,
    sigma_px: float = 1.2,
    iterations: int = 40,
    tol_px: float = 1e-5,
    keep: WindowMask | None = None,
) -> Arr:
    """Refine X-corners ``uv`` (N, 2) px; ``radius_px`` scalar or (N,): the window half-size.

    The window must not reach other edges (half a square on a chessboard), unless ``keep``
    masks them out point-symmetrically (ChArUco markers). Near the image border the window
    shrinks to fit; a corner that runs off (further than its radius) keeps its input position.
    """
    f = smooth(image, sigma_px)
    gx = np.zeros_like(f)
    gy = np.zeros_like(f)
    gx[:, 1:-1] = 0.5 * (f[:, 2:] - f[:, :-2])
    gy[1:-1, :] = 0.5 * (f[2:, :] - f[:-2, :])
    h, w = f.shape
    q0 = np.array(uv, dtype=np.float64).reshape(-1, 2)
    q = q0.copy()
    rad = np.broadcast_to(np.asarray(radius_px, dtype=np.float64), (len(q),)).copy()
    border = np.minimum.reduce([q[:, 0] - 1, q[:, 1] - 1, w - 2 - q[:, 0], h - 2 - q[:, 1]])
    rad = np.minimum(rad, (border - 0.5) / 1.5)
    active = rad >= 1.0
    R = int(np.ceil(1.5 * rad.max(initial=1.0))) + 1
    d = np.arange(-R, R + 1)
    DX, DY = (a.ravel() for a in np.meshgrid(d, d))
    for _ in range(iterations):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        c = np.rint(q[idx]).astype(np.int64)
        U = np.clip(c[:, :1] + DX[None, :], 1, w - 2)
        V = np.clip(c[:, 1:] + DY[None, :], 1, h - 2)
        r2 = (U - q[idx, :1]) ** 2 + (V - q[idx, 1:]) ** 2
        std = rad[idx, None] / 2.0
        wgt = np.exp(-r2 / (2 * std**2)) * (r2 <= (1.5 * rad[idx, None]) ** 2)
        if keep is not None:
            wgt = wgt * keep(idx, U.astype(np.float64), V.astype(np.float64))
        Gx = gx[V, U].astype(np.float64)
        Gy = gy[V, U].astype(np.float64)
        a = (wgt * Gx * Gx).sum(1)
        b = (wgt * Gx * Gy).sum(1)
        cc = (wgt * Gy * Gy).sum(1)
        bx = (wgt * (Gx * Gx * U + Gx * Gy * V)).sum(1)
        by = (wgt * (Gx * Gy * U + Gy * Gy * V)).sum(1)
        det = a * cc - b * b
        ok = det > 1e-9 * (a + cc) ** 2 + 1e-30
        safe = np.where(ok, det, 1.0)[:, None]
        new = np.column_stack([cc * bx - b * by, a * by - b * bx]) / safe
        step = np.linalg.norm(new - q[idx], axis=1)
        lost = ~ok | (np.linalg.norm(new - q0[idx], axis=1) > np.maximum(1.5 * rad[idx], 1.5))
        q[idx[~lost]] = new[~lost]
        q[idx[lost]] = q0[idx[lost]]
        active[idx[lost]] = False
        active[idx[~lost & (step < tol_px)]] = False
    return q


def _edge_offsets(
    f: NDArray[np.float32], P: Arr, n: Arr, half: float
) -> tuple[Arr, NDArray[np.bool_]]:
    """Sub-pixel offset along ``n`` (unit, towards the bright side) of a dark-to-bright edge.

    ``P`` (K, 2) points near the edge, ``half`` the search half-width px. Returns (K,) offsets and
    whether each was found (a clear positive step).
    """
    step = 0.25
    o = np.arange(-half, half + 1e-9, step)
    off = np.zeros(len(P))
    found = np.ones(len(P), bool)
    for _ in range(3):  # re-centre the window on the estimate: unbiased centroid
        oo = off[:, None] + o[None, :]
        X = P[:, :1] + oo * n[0]
        Y = P[:, 1:] + oo * n[1]
        prof = _bilinear(f, X.ravel(), Y.ravel()).reshape(X.shape)
        dprof = np.gradient(prof, step, axis=1)
        win = np.exp(-(o[None, :] ** 2) / (2 * (0.6 * half) ** 2))
        g = np.clip(dprof, 0, None) * win
        s = g.sum(1)
        contrast = prof[:, -1] - prof[:, 0]
        found &= (s > 0) & (contrast > 10.0)
        centre = (g * oo).sum(1) / np.where(s > 0, s, 1.0)
        off = np.where(found, centre, off)
    return off, found


def refine_quads(
    image: NDArray[np.generic], quads: Arr, cells: int, *, sigma_px: float = 0.8
) -> Arr:
    """Refine marker outlines ``quads`` (M, 4, 2) px (TL, TR, BR, BL, clockwise in the image).

    ``cells`` is the marker's side in cells incl. its border (markerSize + 2). Each outer border
    edge is sampled between 12 % and 88 % of its length, a quadratic curve is fitted per side and
    the corners are the intersections of adjacent curves. Markers whose edges are not found keep
    their input corners.
    """
    f = smooth(image, sigma_px)
    Q = np.array(quads, dtype=np.float64).reshape(-1, 4, 2)
    out = Q.copy()
    for m in range(len(Q)):
        curves = []
        for k in range(4):
            a, b = Q[m, k], Q[m, (k + 1) % 4]
            L = float(np.linalg.norm(b - a))
            cell = L / cells
            if cell < 1.5:
                break
            t = (b - a) / L
            n = np.array([t[1], -t[0]])  # outward for a clockwise quad in y-down pixels
            s = L * np.linspace(0.12, 0.88, max(8, int(L / 1.5)))
            P = a[None, :] + s[:, None] * t[None, :]
            off, ok = _edge_offsets(f, P, n, min(0.45 * cell, 4.0))
            if ok.sum() < 6:
                break
            coef = np.polyfit(s[ok], off[ok], 2 if ok.sum() >= 10 else 1)
            curves.append((a, t, n, coef))
        if len(curves) < 4:
            continue
        for k in range(4):
            out[m, k] = _intersect(curves[k - 1], curves[k], Q[m, k])
    return out


def _intersect(c0: tuple[Arr, Arr, Arr, Arr], c1: tuple[Arr, Arr, Arr, Arr], guess: Arr) -> Arr:
    """Intersection of two side curves ``a + s t + e(s) n`` near ``guess`` (tangent iteration)."""
    x = guess.copy()
    for _ in range(8):
        pts, dirs = [], []
        for a, t, n, coef in (c0, c1):
            s = float((x - a) @ t)
            e = float(np.polyval(coef, s))
            de = float(np.polyval(np.polyder(coef), s))
            pts.append(a + s * t + e * n)
            dirs.append(t + de * n)
        A = np.column_stack([dirs[0], -dirs[1]])
        if abs(np.linalg.det(A)) < 1e-9:
            return guess
        lam = np.linalg.solve(A, pts[1] - pts[0])
        new = np.asarray(pts[0] + lam[0] * dirs[0], dtype=np.float64)
        if np.linalg.norm(new - x) < 1e-7:
            return new
        x = new
    return x
