"""Optics and sensor of the second renderer: a defocus-disk-and-Gaussian PSF, then Poisson shot
and Gaussian read noise in electrons, 8-bit quantisation and optional JPEG.

The PSF is a uniform disk of radius ``defocus_px`` (defocus) convolved with a Gaussian of
``sigma_px`` (diffraction and aberrations), tabulated by integrating it over each pixel's
footprint (8 x 8 points per pixel), normalised to 1 and point-symmetric: it blurs, it never
shifts. It acts on the pixel-integrated radiance of :mod:`tests.render2.raster`.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["Sensor", "expose", "psf_kernel"]

Arr = NDArray[np.float64]


def psf_kernel(sigma_px: float, defocus_px: float) -> Arr | None:
    """The (2k+1, 2k+1) PSF kernel, or None for a perfect lens (both zero)."""
    if sigma_px < 0 or defocus_px < 0:
        raise ValueError("PSF sigma and defocus radius must be >= 0 px")
    if sigma_px == 0 and defocus_px == 0:
        return None
    k = int(np.ceil(defocus_px + 4 * sigma_px + 1))
    sub = 8
    g = (np.arange((2 * k + 1) * sub) + 0.5) / sub - (k + 0.5)  # sub-sample centres, px
    X, Y = np.meshgrid(g, g)
    if defocus_px > 0:
        disk = (defocus_px**2 >= X**2 + Y**2).astype(np.float64)
    else:
        disk = np.zeros_like(X)
        c = disk.shape[0] // 2
        disk[c - 1 : c + 1, c - 1 : c + 1] = 1.0  # a point at the centre (a 1/4 px box)
    fine = disk
    if sigma_px > 0:
        fine = cv2.GaussianBlur(disk, (0, 0), sigma_px * sub, borderType=cv2.BORDER_CONSTANT)
    kern = fine.reshape(2 * k + 1, sub, 2 * k + 1, sub).sum(axis=(1, 3))
    kern = 0.5 * (kern + kern[::-1, ::-1])  # exact point symmetry
    return np.asarray(kern / kern.sum(), dtype=np.float64)


@dataclass(frozen=True)
class Sensor:
    """Exposure and noise. ``full_well_e``: electrons at radiance 1; ``read_noise_e``: Gaussian
    read noise; ``dn_per_e`` the gain (DN per electron), ``offset_dn`` the black level;
    ``jpeg_quality`` 0 for none (PNG-like lossless), else OpenCV's JPEG quality 1..100."""

    sigma_px: float = 0.0
    defocus_px: float = 0.0
    full_well_e: float = 0.0
    read_noise_e: float = 0.0
    dn_per_e: float = 0.0
    offset_dn: float = 6.0
    jpeg_quality: int = 0

    @property
    def noisy(self) -> bool:
        """Whether any noise is added (then an rng is required)."""
        return self.full_well_e > 0 or self.read_noise_e > 0

    def scale_dn(self) -> float:
        """DN of radiance 1 (noise-free)."""
        return 240.0 if self.full_well_e <= 0 else self.full_well_e * self.dn_per_e


def expose(radiance: Arr, sensor: Sensor, rng: np.random.Generator | None) -> NDArray[np.uint8]:
    """The 8-bit grey image (H, W) of a pixel-integrated radiance map (H, W), 0..1."""
    kern = psf_kernel(sensor.sigma_px, sensor.defocus_px)
    img = (
        radiance
        if kern is None
        else cv2.filter2D(radiance, -1, kern, borderType=cv2.BORDER_REFLECT)
    )
    if sensor.noisy:
        if rng is None:
            raise ValueError("the sensor adds noise: pass an rng")
        electrons = np.clip(img, 0, None) * sensor.full_well_e
        if sensor.full_well_e > 0:
            electrons = rng.poisson(electrons).astype(np.float64)
        electrons = electrons + rng.normal(0.0, sensor.read_noise_e, img.shape)
        dn = sensor.offset_dn + electrons * sensor.dn_per_e
    else:
        dn = sensor.offset_dn + img * sensor.scale_dn()
    out = np.clip(np.rint(dn), 0, 255).astype(np.uint8)
    if sensor.jpeg_quality:
        ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(sensor.jpeg_quality)])
        if not ok:
            raise ValueError("JPEG encoding failed")
        out = np.asarray(cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE), dtype=np.uint8)
    return out
