"""The lens distortion models calwatch calibrates and stores, with OpenCV's coefficient counts."""

from __future__ import annotations

from enum import StrEnum

__all__ = ["DistortionModel"]


class DistortionModel(StrEnum):
    """OpenCV radial-tangential with 5/8/12/14 coefficients, or the 4-coefficient fisheye.

    radtan order: ``(k1, k2, p1, p2, k3[, k4, k5, k6[, s1, s2, s3, s4[, tx, ty]]])``
    (``cv2.projectPoints``); fisheye: ``(k1, k2, k3, k4)`` (``cv2.fisheye``, equidistant).
    """

    RADTAN5 = "radtan5"
    RADTAN8 = "radtan8"
    RADTAN12 = "radtan12"
    RADTAN14 = "radtan14"
    FISHEYE = "fisheye"

    @property
    def n_coefficients(self) -> int:
        return _COUNTS[self]

    @property
    def is_fisheye(self) -> bool:
        return self is DistortionModel.FISHEYE


_COUNTS = {
    DistortionModel.RADTAN5: 5,
    DistortionModel.RADTAN8: 8,
    DistortionModel.RADTAN12: 12,
    DistortionModel.RADTAN14: 14,
    DistortionModel.FISHEYE: 4,
}
