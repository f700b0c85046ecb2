"""Where corners are refined: in the distorted image, or in locally undistorted patches.

Both corner refinements fit straight edges around each corner. Lens distortion bends those
edges, and a refinement in the image moves every corner to the convex side: under barrel
distortion the board's image grows by about ``kappa * s**2 / 2`` (~0.5e-4 at k1 = -0.35), a scale
error that moves a hand-eye X along the optical axis. With the intrinsics known before detection
(the hand-eye path), corners can instead be refined in small patches resampled into undistorted
coordinates (:mod:`registry.core.undistorted_refine`), which removes that bias.
"""

from __future__ import annotations

import hashlib
import json
from enum import StrEnum

from registry.core.camera import CameraModel

__all__ = ["CornerSpace", "intrinsics_digest"]


class CornerSpace(StrEnum):
    """``image``: refine in the distorted image; ``undistorted``: refine in locally undistorted
    patches (needs the camera's intrinsics)."""

    IMAGE = "image"
    UNDISTORTED = "undistorted"


def intrinsics_digest(camera: CameraModel) -> str:
    """``sha256:<hex>`` of everything in ``camera`` that decides undistorted corners: K, the
    distortion family and coefficients, and the image size."""
    blob = json.dumps(
        [
            camera.K.tolist(),
            camera.model.family,  # "radtan" or "fisheye": the digest predates the exact model
            camera.dist.tolist(),
            list(camera.image_size),
        ]
    ).encode()
    return f"sha256:{hashlib.sha256(blob).hexdigest()}"
