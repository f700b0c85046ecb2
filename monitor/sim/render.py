"""Geometrically exact rendering of planar targets through a distorted camera (inverse mapping).

For every output pixel the ray is found by *undistorting* the pixel (the exact inverse of the
camera's forward model, :meth:`CameraModel.undistort_points`), intersected with each target plane
(a homography of the normalised ray), and the target's analytic texture is looked up there. Pixels
on an edge (any 3x3 neighbour differs) are supersampled with n sub-pixel rays (a Fibonacci lattice)
(bilinear interpolation of the exact per-pixel ray map, error < 1e-3 px) and box-filtered: the
pixel value is the area average of the texture over the pixel. Then optional Gaussian blur,
illumination gradient and vignetting, Gaussian read noise and shot noise, 8-bit output.

Pixel convention (OpenCV): the centre of pixel (col u, row v) is at (u, v).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import RectBivariateSpline

from registry.core.camera import CameraModel
from registry.core.frames import FramedTransform
from registry.errors import InvalidInput

__all__ = [
    "Placement",
    "RayMap",
    "RenderSettings",
    "RenderTimings",
    "Texture",
    "fibonacci_lattice",
    "make_background",
    "render_scene",
]

Arr = NDArray[np.float64]
F32 = NDArray[np.float32]
Flt = NDArray[np.floating[Any]]


class Texture(Protocol):
    """What the renderer needs of a planar texture (see :mod:`monitor.sim.textures`)."""

    @property
    def front_is_minus_z(self) -> bool | None: ...

    def inside(self, x: Flt, y: Flt) -> NDArray[np.bool_]: ...

    def reflectance(self, x: Flt, y: Flt) -> Flt: ...


@dataclass(frozen=True)
class Placement:
    """One planar texture at ``T_cam_target`` (parent ``cam``; the plane is the child's z = 0)."""

    texture: Texture
    T_cam_target: FramedTransform

    def __post_init__(self) -> None:
        if self.T_cam_target.parent != "cam":
            raise InvalidInput(f"placement pose must be T_cam_*, got {self.T_cam_target.name}")


@dataclass(frozen=True)
class RenderSettings:
    """Image formation. Levels in DN (0..255), ``blur_sigma_px`` px, noise in DN.

    ``supersample``: rays per edge pixel (a Fibonacci number; 1 = point sampling); default 55
    up to 1.5 Mpx and 21 above (measured: both keep corners within 0.02 px of the truth).
    ``shot_gain_e_per_dn``: electrons per DN for the shot (Poisson) noise, 0 disables it.
    ``gradient``: relative illumination change across the image width (linear ramp, direction
    ``gradient_angle_rad``); ``vignetting``: relative fall-off at the image corner (cos^4-like).
    """

    supersample: int | None = None
    black_dn: float = 30.0
    white_dn: float = 215.0
    back_dn: float = 90.0
    blur_sigma_px: float = 0.0
    read_noise_dn: float = 0.0
    shot_gain_e_per_dn: float = 0.0
    gradient: float = 0.0
    gradient_angle_rad: float = 0.0
    vignetting: float = 0.0

    def __post_init__(self) -> None:
        if self.supersample not in (None, 1):
            fibonacci_lattice(self.supersample)
        if self.blur_sigma_px < 0 or self.read_noise_dn < 0 or self.shot_gain_e_per_dn < 0:
            raise InvalidInput("blur sigma, read noise and shot gain must be >= 0")

    def rays_per_edge_pixel(self, size: tuple[int, int]) -> int:
        """The supersampling used for an image of ``size`` (width, height)."""
        if self.supersample is not None:
            return self.supersample
        return 55 if size[0] * size[1] <= 1_500_000 else 21


@dataclass
class RenderTimings:
    """Where the time went, seconds (filled by :func:`render_scene` when given)."""

    mapping: float = 0.0
    sampling: float = 0.0
    finishing: float = 0.0

    @property
    def total(self) -> float:
        """Sum of the parts, s."""
        return self.mapping + self.sampling + self.finishing


@dataclass(frozen=True, eq=False)
class RayMap:
    """Normalised undistorted ray ``(x, y)`` of every pixel centre of a camera: two (H, W) maps.

    Depends only on the camera: build once per camera and reuse across frames.
    """

    camera: CameraModel
    x: Arr = field(repr=False)
    y: Arr = field(repr=False)
    _jac: tuple[F32, F32, F32, F32] | None = field(default=None, repr=False)
    _f32: tuple[NDArray[np.float32], NDArray[np.float32]] | None = field(default=None, repr=False)

    @classmethod
    def for_camera(cls, camera: CameraModel, *, step_px: int | None = None) -> RayMap:
        """Per-pixel undistortion, exact (iterated to convergence) on a grid of ``step_px``.

        Between grid nodes the rays are interpolated by bicubic splines (error < 1e-4 px for
        any lens OpenCV's models describe sensibly, checked in the tests). Default step: 1
        (exact everywhere) up to 1 Mpx, 4 above.
        """
        w, h = camera.image_size
        step = step_px or (1 if w * h <= 1_000_000 else 4)
        us = np.unique(np.r_[np.arange(0, w, step), w - 1]).astype(np.float64)
        vs = np.unique(np.r_[np.arange(0, h, step), h - 1]).astype(np.float64)
        U, V = np.meshgrid(us, vs)
        xy = camera.undistort_points(np.column_stack([U.ravel(), V.ravel()]))
        gx, gy = xy[:, 0].reshape(len(vs), len(us)), xy[:, 1].reshape(len(vs), len(us))
        if step == 1:
            return cls(camera, gx, gy)
        fu, fv = np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64)
        x = RectBivariateSpline(vs, us, gx, kx=3, ky=3)(fv, fu)
        y = RectBivariateSpline(vs, us, gy, kx=3, ky=3)(fv, fu)
        return cls(camera, np.asarray(x, np.float64), np.asarray(y, np.float64))

    def float32(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """The ray maps as float32 (for the fast centre pass)."""
        if self._f32 is None:
            object.__setattr__(self, "_f32", (self.x.astype(np.float32), self.y.astype(np.float32)))
        assert self._f32 is not None
        return self._f32

    def jacobian(self) -> tuple[F32, F32, F32, F32]:
        """Per-pixel derivatives (dx/du, dx/dv, dy/du, dy/dv) of the rays, (H, W) each."""
        if self._jac is None:
            jac = tuple(
                np.gradient(m, axis=a).astype(np.float32) for m in (self.x, self.y) for a in (1, 0)
            )
            object.__setattr__(self, "_jac", jac)
        assert self._jac is not None
        return self._jac

    def around(
        self, pu: NDArray[np.int64], pv: NDArray[np.int64], du: Arr, dv: Arr
    ) -> tuple[F32, F32]:
        """Rays (M, n) float32 at offsets du, dv (n,) px around pixel centres (pu, pv) (M,).

        First-order expansion about the centre (|offset| <= 0.5 px): error < 1e-3 px; float32
        keeps 2e-8 m on a plate at 1 m.
        """
        xu, xv, yu, yv = self.jacobian()
        d_u = du.astype(np.float32)
        d_v = dv.astype(np.float32)
        x = self.x[pv, pu].astype(np.float32)[:, None] + xu[pv, pu][:, None] * d_u
        x += xv[pv, pu][:, None] * d_v
        y = self.y[pv, pu].astype(np.float32)[:, None] + yu[pv, pu][:, None] * d_u
        y += yv[pv, pu][:, None] * d_v
        return x, y


def make_background(
    size: tuple[int, int], rng: np.random.Generator, *, clutter: int = 25, base_dn: float = 90.0
) -> NDArray[np.float32]:
    """A cluttered, textured background (H, W) DN: blurred shapes on fine texture."""
    w, h = size
    img = np.full((h, w), base_dn, np.float32)
    for _ in range(clutter):
        dn = float(rng.uniform(40, 180))
        cx, cy = int(rng.integers(0, w)), int(rng.integers(0, h))
        a, b = (
            int(rng.integers(w // 40 + 2, w // 6 + 3)),
            int(rng.integers(h // 40 + 2, h // 6 + 3)),
        )
        if rng.random() < 0.5:
            cv2.ellipse(
                img, (cx, cy), (a, b), float(rng.uniform(0, 180)), 0, 360, dn, -1, cv2.LINE_AA
            )
        else:
            cv2.rectangle(img, (cx - a, cy - b), (cx + a, cy + b), dn, -1, cv2.LINE_AA)
    img = np.asarray(cv2.GaussianBlur(img, (0, 0), max(1.0, w / 800)), dtype=np.float32)
    grain = rng.normal(0.0, 6.0, (h // 4 + 1, w // 4 + 1)).astype(np.float32)
    img += cv2.resize(grain, (w, h), interpolation=cv2.INTER_CUBIC)[:h, :w]
    return np.clip(img, 0, 255).astype(np.float32)


def _sample(
    placements: list[tuple[Texture, Arr]], xr: Flt, yr: Flt, s: RenderSettings
) -> tuple[Flt, NDArray[np.bool_]]:
    """Intensity (N,) DN of rays (xr, yr) (N,) and whether any plate was hit (nearest wins)."""
    n = xr.shape[0]
    best = np.full(n, np.inf)
    val = np.zeros(n)
    for tex, Hinv in placements:
        h = [float(c) for c in Hinv.ravel()]  # Python floats keep float32 rays in float32
        q0 = h[0] * xr + h[1] * yr + h[2]
        q1 = h[3] * xr + h[4] * yr + h[5]
        q2 = h[6] * xr + h[7] * yr + h[8]
        front = q2 > 1e-12  # depth along the ray is 1 / q2
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(front, q0 / q2, np.inf)
            y = np.where(front, q1 / q2, np.inf)
            depth = np.where(front, 1.0 / q2, np.inf)
        hit = front & tex.inside(x, y) & (depth < best)
        if not np.any(hit):
            continue
        idx = np.flatnonzero(hit)
        refl = tex.reflectance(x[idx], y[idx])
        val[idx] = s.black_dn + (s.white_dn - s.black_dn) * refl
        best[idx] = depth[idx]
    return val, np.isfinite(best)


def _homographies(placements: list[Placement]) -> list[tuple[Texture, Arr]]:
    out = []
    for p in placements:
        M = p.T_cam_target.matrix
        R, t = M[:3, :3], M[:3, 3]
        H = np.column_stack([R[:, 0], R[:, 1], t])
        facing = float(R[:, 2] @ t)  # > 0: the camera is on the target's -z side
        tex = p.texture
        if tex.front_is_minus_z is not None and (facing > 0) != tex.front_is_minus_z:
            tex = _Back(tex)
        out.append((tex, np.asarray(np.linalg.inv(H), dtype=np.float64)))
    return out


@dataclass(frozen=True)
class _Back:
    """The unprinted back of a plate."""

    of: Texture
    front_is_minus_z: bool | None = None

    def inside(self, x: Flt, y: Flt) -> NDArray[np.bool_]:
        return self.of.inside(x, y)

    def reflectance(self, x: Flt, y: Flt) -> Flt:
        return np.full(x.shape, 0.55, dtype=x.dtype)


def render_scene(
    camera: CameraModel,
    placements: list[Placement],
    *,
    settings: RenderSettings | None = None,
    rng: np.random.Generator | None = None,
    background: NDArray[np.float32] | None = None,
    rays: RayMap | None = None,
    timings: RenderTimings | None = None,
) -> NDArray[np.uint8]:
    """Render planar targets into a grey uint8 image (H, W) of ``camera``.

    ``background`` (H, W) DN where no plate is hit (default: a flat ``back_dn``); ``rays`` a
    :class:`RayMap` of this camera to reuse; ``rng`` is required when noise is on.
    """
    s = settings or RenderSettings()
    w, h = camera.image_size
    if background is not None and background.shape != (h, w):
        raise InvalidInput(f"background has shape {background.shape}, expected {(h, w)}")
    if (s.read_noise_dn > 0 or s.shot_gain_e_per_dn > 0) and rng is None:
        raise InvalidInput("noise is enabled but no rng was given")
    t0 = time.perf_counter()
    if rays is None or rays.camera is not camera:
        rays = RayMap.for_camera(camera)
    planes = _homographies(placements)
    t1 = time.perf_counter()
    bg = background if background is not None else np.full((h, w), s.back_dn, np.float32)
    # Centre samples in float32 (2e-8 m on the plate): only uniform pixels keep these values;
    # edge pixels are re-sampled in float64 below.
    x32, y32 = rays.float32()
    val, hit = _sample(planes, x32.ravel(), y32.ravel(), s)
    img = np.where(hit, val, bg.ravel()).reshape(h, w)
    if s.rays_per_edge_pixel(camera.image_size) > 1:
        # Edges of the plates only: a textured background needs no supersampling.
        plates = np.where(hit, val, -50.0).reshape(h, w)
        img = _supersample_edges(img, plates, planes, rays, bg, s)
    t2 = time.perf_counter()
    out = _finish(img, s, rng)
    t3 = time.perf_counter()
    if timings is not None:
        timings.mapping += t1 - t0
        timings.sampling += t2 - t1
        timings.finishing += t3 - t2
    return out


def _supersample_edges(
    img: Arr,
    plates: Arr,
    planes: list[tuple[Texture, Arr]],
    rays: RayMap,
    bg: NDArray[np.float32],
    s: RenderSettings,
) -> Arr:
    f = plates.astype(np.float32)
    k = np.ones((3, 3), np.uint8)
    edge = (cv2.dilate(f, k) - cv2.erode(f, k)) > 1e-3
    vv, uu = np.nonzero(edge)
    if vv.size == 0:
        return img
    du, dv = fibonacci_lattice(s.rays_per_edge_pixel((img.shape[1], img.shape[0])))
    n = du.size
    out = img.copy()
    chunk = max(1, 2_000_000 // n)
    for a in range(0, vv.size, chunk):
        pv, pu = vv[a : a + chunk], uu[a : a + chunk]
        xr, yr = rays.around(pu, pv, du[None, :], dv[None, :])
        val, hit = _sample(planes, xr.ravel(), yr.ravel(), s)
        back = np.repeat(bg[pv, pu].astype(np.float64), n)
        val = np.where(hit, val, back)
        out[pv, pu] = val.reshape(-1, n).mean(axis=1)
    return out


_FIBONACCI = (1, 2, 3, 5, 8, 13, 21, 34, 55, 89, 144, 233)


def fibonacci_lattice(n: int) -> tuple[Arr, Arr]:
    """Sub-pixel sample offsets (n,), (n,) px in (-0.5, 0.5): a Fibonacci rank-1 lattice.

    ``n`` must be a Fibonacci number >= 5. Every row and every column offset ``(k + 0.5) / n -
    0.5`` occurs once (centroid exactly at the pixel centre), so even an axis-aligned edge sees
    ``n`` distinct sample positions; a square n x n grid would see only sqrt(n) of them.
    """
    if n not in _FIBONACCI or n < 5:
        raise InvalidInput(f"supersample must be a Fibonacci number (5..233), got {n}")
    g = _FIBONACCI[_FIBONACCI.index(n) - 1]
    i = np.arange(n)
    return (i + 0.5) / n - 0.5, ((i * g) % n + 0.5) / n - 0.5


def _finish(img: Arr, s: RenderSettings, rng: np.random.Generator | None) -> NDArray[np.uint8]:
    h, w = img.shape
    f = img.astype(np.float32)
    if s.gradient or s.vignetting:
        u = (np.arange(w, dtype=np.float32) - (w - 1) / 2) / w
        v = (np.arange(h, dtype=np.float32) - (h - 1) / 2) / w
        U, V = np.meshgrid(u, v)
        gain = 1.0 + s.gradient * (
            U * np.cos(s.gradient_angle_rad) + V * np.sin(s.gradient_angle_rad)
        )
        if s.vignetting:
            r2 = (U**2 + V**2) / (0.25 + 0.25 * (h / w) ** 2)
            gain *= 1.0 - s.vignetting * r2
        f *= gain.astype(np.float32)
    if s.blur_sigma_px > 0:
        f = np.asarray(cv2.GaussianBlur(f, (0, 0), s.blur_sigma_px), dtype=np.float32)
    if rng is not None and (s.shot_gain_e_per_dn > 0 or s.read_noise_dn > 0):
        var = np.full(f.shape, s.read_noise_dn**2, np.float32)
        if s.shot_gain_e_per_dn > 0:
            var += np.clip(f, 0, None) / np.float32(s.shot_gain_e_per_dn)
        f += np.sqrt(var) * rng.standard_normal(f.shape, dtype=np.float32)
    return np.clip(np.rint(f), 0, 255).astype(np.uint8)
