"""Analytic supersampling: every pixel is the mean of S x S sub-pixel rays, each one the exact
inverse of the lens model at its own sub-pixel position, intersected with the board plane.

Differs on purpose from ``monitor.sim.render`` (which undistorts pixel centres only, expands
the ray map to first order for edge pixels and samples those on a Fibonacci lattice): here every
pixel, edge or not, gets S x S samples on a sheared grid, and each sample's ray is Newton-solved
through the lens (:meth:`Lens.rays`), no interpolation. The sheared grid puts sample (i, j) at
``((i + (j + 1/2) / S) / S - 1/2, (j + (i + 1/2) / S) / S - 1/2)`` px from the pixel centre: S^2
distinct columns and rows (an axis-aligned edge sees S^2 coverage levels, not S), centroid at the
centre, point-symmetric (no shift between renders and OpenCV's pixel convention).

What the pixel integrates is the radiance ``albedo(board point) * light(board point) *
vignette(ray)``, or the background where the ray misses the plate: ``light`` a linear gradient
over the board, ``vignette`` ``cos(theta)^p`` of the true ray angle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel
from tests.render2.board import Board
from tests.render2.lens import Lens

__all__ = ["Lighting", "SampleRays", "render_radiance", "sheared_grid"]

F32 = NDArray[np.float32]
Arr = NDArray[np.float64]


def sheared_grid(S: int) -> tuple[Arr, Arr]:
    """Sub-pixel offsets (S*S,), (S*S,) px of the sheared S x S grid (see the module docstring)."""
    if S < 1:
        raise ValueError(f"supersampling S must be >= 1, got {S}")
    i, j = (a.ravel().astype(np.float64) for a in np.meshgrid(np.arange(S), np.arange(S)))
    return (i + (j + 0.5) / S) / S - 0.5, (j + (i + 0.5) / S) / S - 0.5


@dataclass(frozen=True, eq=False)
class SampleRays:
    """Exact normalised rays ``x, y`` (H, W, S*S) float32 of every sub-pixel sample of a camera,
    and ``cx, cy`` (H, W) float64 of the pixel centres."""

    camera: CameraModel
    S: int
    x: F32
    y: F32
    cx: Arr
    cy: Arr

    @classmethod
    def for_camera(cls, camera: CameraModel, S: int) -> SampleRays:
        """Newton-solve every sample: pixel centres from the distorted point, sub-samples from
        the first-order prediction of their centre's ray (then 1-2 Newton steps suffice)."""
        lens = Lens.of(camera)
        w, h = camera.image_size
        du, dv = sheared_grid(S)
        n = du.size
        vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
        cx, cy = lens.rays(uu.ravel(), vv.ravel())
        CX, CY = cx.reshape(h, w), cy.reshape(h, w)
        xu, xv = np.gradient(CX, axis=1), np.gradient(CX, axis=0)
        yu, yv = np.gradient(CY, axis=1), np.gradient(CY, axis=0)
        X = np.empty((h, w, n), np.float32)
        Y = np.empty((h, w, n), np.float32)
        rows = max(1, 400_000 // (w * n))
        for r0 in range(0, h, rows):
            sl = slice(r0, min(h, r0 + rows))
            m = vv[sl].shape[0]
            U = (uu[sl][..., None] + du).ravel()
            V = (vv[sl][..., None] + dv).ravel()
            sx0 = (CX[sl][..., None] + xu[sl][..., None] * du + xv[sl][..., None] * dv).ravel()
            sy0 = (CY[sl][..., None] + yu[sl][..., None] * du + yv[sl][..., None] * dv).ravel()
            sx, sy = lens.rays(U, V, start=(sx0, sy0))
            X[sl] = sx.reshape(m, w, n)
            Y[sl] = sy.reshape(m, w, n)
        return cls(camera, S, X, Y, CX, CY)


@dataclass(frozen=True)
class Lighting:
    """Board illumination and lens fall-off.

    ``gradient``: relative change of the light across the board's width along
    ``gradient_angle_rad`` (board frame); ``vignette_power`` p of ``cos(theta)^p`` (0: none);
    ``background``: radiance where no board is seen (a smooth pattern of this mean).
    """

    gradient: float = 0.0
    gradient_angle_rad: float = 0.0
    vignette_power: float = 0.0
    background: float = 0.35


def _background(x: Arr, y: Arr, light: Lighting) -> Arr:
    return light.background * (1 + 0.25 * np.sin(3.1 * x + 1.0) * np.cos(2.3 * y + 0.4))


def _vignette(x: Arr, y: Arr, light: Lighting) -> Arr | float:
    if not light.vignette_power:
        return 1.0
    return np.asarray((1 + x * x + y * y) ** np.float32(-light.vignette_power / 2))


def _plate_box(rays: SampleRays, board: Board, T: Arr) -> tuple[int, int, int, int] | None:
    """Pixel rows and columns [r0, r1) x [c0, c1) that can see the plate (2 px guard)."""
    x0, x1, y0, y1 = board.extent()
    t = np.linspace(0.0, 1.0, 41)
    edge = np.concatenate(
        [
            np.column_stack([x0 + (x1 - x0) * t, np.full_like(t, y0)]),
            np.column_stack([x0 + (x1 - x0) * t, np.full_like(t, y1)]),
            np.column_stack([np.full_like(t, x0), y0 + (y1 - y0) * t]),
            np.column_stack([np.full_like(t, x1), y0 + (y1 - y0) * t]),
        ]
    )
    P = edge @ T[:3, :2].T + T[:3, 3]
    if np.any(P[:, 2] <= 1e-6):
        return (0, rays.x.shape[0], 0, rays.x.shape[1])  # the plate reaches behind the camera
    uv = Lens.of(rays.camera).project(P)
    h, w = rays.x.shape[:2]
    c0, r0 = np.floor(uv.min(axis=0) - 2).astype(int)
    c1, r1 = np.ceil(uv.max(axis=0) + 3).astype(int)
    c0, c1, r0, r1 = max(c0, 0), min(c1, w), max(r0, 0), min(r1, h)
    return None if c0 >= c1 or r0 >= r1 else (r0, r1, c0, c1)


def render_radiance(
    rays: SampleRays, board: Board, T_cam_board: Arr, lighting: Lighting | None = None
) -> Arr:
    """Pixel-integrated radiance (H, W), 0..1, of ``board`` at ``T_cam_board`` (4, 4), m.

    Pixels that cannot see the plate (outside its projected outline's box) take the smooth
    background at their centre ray; every other pixel is supersampled.
    """
    light = lighting or Lighting()
    out = _background(rays.cx, rays.cy, light) * _vignette(rays.cx, rays.cy, light)
    box = _plate_box(rays, board, T_cam_board)
    if box is None:
        return np.asarray(out)
    R, t = T_cam_board[:3, :3], T_cam_board[:3, 3]
    Hinv = np.linalg.inv(np.column_stack([R[:, 0], R[:, 1], t]))
    front = float(R[:, 2] @ t) > 0  # camera on the board's -z side: the printed face is seen
    x0, x1, y0, y1 = board.extent()
    ctr = ((x0 + x1) / 2, (y0 + y1) / 2)
    gdir = (np.cos(light.gradient_angle_rad), np.sin(light.gradient_angle_rad))
    gk = light.gradient / (x1 - x0)
    hh = [np.float32(c) for c in Hinv.ravel()]
    b0, b1, c0, c1 = box
    n = rays.x.shape[2]
    rows = max(1, 600_000 // ((c1 - c0) * n))
    for r0 in range(b0, b1, rows):
        r1 = min(b1, r0 + rows)
        xr = rays.x[r0:r1, c0:c1]
        yr = rays.y[r0:r1, c0:c1]
        q2 = hh[6] * xr + hh[7] * yr + hh[8]
        ok = q2 > 1e-9
        q2 = np.where(ok, q2, np.float32(1.0))
        bx = (hh[0] * xr + hh[1] * yr + hh[2]) / q2
        by = (hh[3] * xr + hh[4] * yr + hh[5]) / q2
        alb, on = board.albedo(bx, by)
        on &= ok
        if not front:
            alb = np.full_like(alb, 0.5)
        lit = alb * (1 + gk * (gdir[0] * (bx - ctr[0]) + gdir[1] * (by - ctr[1])))
        val = np.where(on, lit, _background(xr, yr, light)) * _vignette(xr, yr, light)
        out[r0:r1, c0:c1] = val.mean(axis=2, dtype=np.float64)
    return np.asarray(out)
