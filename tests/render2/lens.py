"""The second renderer's own lens model: OpenCV's radial-tangential (4/5/8/12) and fisheye (4)
projection written out in numpy, forward and inverse, independent of ``cv2.projectPoints``.

Normalised coordinates ``xy`` (N, 2) are ``(X/Z, Y/Z)`` of a ray in the camera frame (OpenCV
optical frame); pixels ``uv`` (N, 2) follow OpenCV's convention: the centre of pixel (col 0,
row 0) is at (0.0, 0.0), so the pixel (c, r) covers [c - 0.5, c + 0.5) x [r - 0.5, r + 0.5).
The inverse (:meth:`Lens.rays`) is Newton's method on the forward model from a given or a
trivial start, iterated until the pixel residual is below 1e-10 px.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel
from registry.core.distortion import DistortionModel

__all__ = ["CAMERAS", "Lens", "camera_named"]

Arr = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Lens:
    """Intrinsics read from a :class:`CameraModel` (parameters only; projection is ours)."""

    fx: float
    fy: float
    cx: float
    cy: float
    coeffs: tuple[float, ...]
    fisheye: bool
    size: tuple[int, int]

    @classmethod
    def of(cls, cam: CameraModel) -> Lens:
        """The lens of ``cam`` (zero skew required; radtan with 4, 5, 8 or 12 coefficients)."""
        if cam.K[0, 1] != 0.0:
            raise ValueError("render2 supports zero-skew cameras only")
        d = tuple(float(c) for c in cam.dist)
        fisheye = cam.model is DistortionModel.FISHEYE
        if not fisheye and len(d) not in (4, 5, 8, 12):
            raise ValueError(f"render2 radtan lens needs 4, 5, 8 or 12 coefficients, got {len(d)}")
        return cls(cam.fx, cam.fy, cam.cx, cam.cy, d, fisheye, cam.image_size)

    # -- forward ------------------------------------------------------------------------------
    def distort(self, x: Arr, y: Arr) -> tuple[Arr, Arr]:
        """Distorted normalised coordinates of undistorted ``x, y`` (any equal shapes)."""
        if self.fisheye:
            k1, k2, k3, k4 = self.coeffs
            r = np.hypot(x, y)
            th = np.arctan(r)
            t2 = th * th
            thd = th * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
            s = np.where(r > 1e-12, thd / np.maximum(r, 1e-300), 1.0)
            return x * s, y * s
        c = (*self.coeffs, *([0.0] * (12 - len(self.coeffs))))
        k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = c
        r2 = x * x + y * y
        num = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        den = 1 + r2 * (k4 + r2 * (k5 + r2 * k6))
        rad = num / den
        xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + r2 * (s1 + r2 * s2)
        yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y + r2 * (s3 + r2 * s4)
        return xd, yd

    def pixels(self, x: Arr, y: Arr) -> tuple[Arr, Arr]:
        """Pixel coordinates ``u, v`` of undistorted normalised ``x, y``."""
        xd, yd = self.distort(x, y)
        return self.fx * xd + self.cx, self.fy * yd + self.cy

    def project(self, P_cam: Arr) -> Arr:
        """Pixels (N, 2) of points (N, 3) m in the camera frame (z > 0)."""
        u, v = self.pixels(P_cam[:, 0] / P_cam[:, 2], P_cam[:, 1] / P_cam[:, 2])
        return np.column_stack([u, v])

    # -- inverse ------------------------------------------------------------------------------
    def rays(
        self, u: Arr, v: Arr, start: tuple[Arr, Arr] | None = None, max_iter: int = 60
    ) -> tuple[Arr, Arr]:
        """Undistorted normalised ``x, y`` whose pixels are ``u, v`` (Newton, numeric Jacobian).

        ``start``: an initial guess (e.g. a neighbour's exact ray); default the distorted
        normalised point. Raises if any point does not converge to 1e-10 px.
        """
        xd = (u - self.cx) / self.fx
        yd = (v - self.cy) / self.fy
        x, y = (xd.copy(), yd.copy()) if start is None else (start[0].copy(), start[1].copy())
        h = 1e-7
        for _ in range(max_iter):
            fx, fy = self.distort(x, y)
            ex, ey = fx - xd, fy - yd
            if max(np.abs(ex).max(initial=0.0) * self.fx, np.abs(ey).max(initial=0.0) * self.fy) < (
                1e-10
            ):
                return x, y
            ax, ay = self.distort(x + h, y)
            bx, by = self.distort(x, y + h)
            j11, j21 = (ax - fx) / h, (ay - fy) / h
            j12, j22 = (bx - fx) / h, (by - fy) / h
            det = j11 * j22 - j12 * j21
            x = x - (j22 * ex - j12 * ey) / det
            y = y - (-j21 * ex + j11 * ey) / det
        raise ValueError("render2: undistortion did not converge (lens not invertible here)")


def _cam(
    K: tuple[float, float, float, float],
    dist: tuple[float, ...],
    fisheye: bool = False,
    size: tuple[int, int] = (640, 480),
) -> CameraModel:
    fx, fy, cx, cy = K
    Km = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    model = DistortionModel.FISHEYE if fisheye else "radtan"
    return CameraModel(Km, np.array(dist), size, model)


CAMERAS: dict[str, CameraModel] = {
    # Strong barrel radtan-5 (k1 = -0.35): ~35 px of distortion at the image corners.
    "strong": _cam((505.0, 507.5, 322.6, 237.9), (-0.35, 0.16, 0.0011, -0.0007, -0.035)),
    # The 8-coefficient rational model as OpenCV's CALIB_RATIONAL_MODEL fits wide lenses.
    "rational": _cam(
        (468.0, 469.2, 317.4, 243.1),
        (1.9, 0.62, 0.0006, -0.0009, 0.015, 2.28, 1.18, 0.09),
    ),
    # OpenCV fisheye (equidistant + 4 coefficients), ~125 deg diagonal field of view.
    "fisheye": _cam((285.0, 285.6, 321.8, 238.4), (0.021, -0.013, 0.0042, -0.0011), fisheye=True),
    # No distortion at all: the control case for the board-scale study.
    "pinhole": _cam((505.0, 507.5, 322.6, 237.9), (0.0, 0.0, 0.0, 0.0, 0.0)),
}
"""The second renderer's cameras, 640x480 (true intrinsics; what the solves are given)."""


def camera_named(name: str) -> CameraModel:
    """One of :data:`CAMERAS`; raises KeyError naming the choices."""
    if name not in CAMERAS:
        raise KeyError(f"unknown render2 camera {name!r}: expected one of {', '.join(CAMERAS)}")
    return CAMERAS[name]
