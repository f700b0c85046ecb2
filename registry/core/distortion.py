"""The lens distortion models calwatch calibrates, stores and projects through: the one enum.

Names at the edges (ROS ``camera_info`` and Foxglove's ``plumb_bob`` / ``rational_polynomial`` /
``equidistant`` / ``kannala_brandt``) are converted in :mod:`registry.io.ros_distortion`.
"""

from __future__ import annotations

from enum import StrEnum

from registry.errors import InvalidInput

__all__ = ["RADTAN_LENGTHS", "DistortionModel"]

RADTAN_LENGTHS = (0, 4, 5, 8, 12, 14)
"""Lengths of OpenCV radial-tangential coefficient vectors ``cv2.projectPoints`` accepts."""


class DistortionModel(StrEnum):
    """OpenCV radial-tangential with 5/8/12/14 coefficients, or the 4-coefficient fisheye.

    radtan order: ``(k1, k2, p1, p2, k3[, k4, k5, k6[, s1, s2, s3, s4[, tx, ty]]])``
    (``cv2.projectPoints``); fisheye: ``(k1, k2, k3, k4)`` (``cv2.fisheye``, equidistant).
    A radtan vector of 0 or 4 coefficients is OpenCV's radtan5 with the missing ones zero.
    """

    RADTAN5 = "radtan5"
    RADTAN8 = "radtan8"
    RADTAN12 = "radtan12"
    RADTAN14 = "radtan14"
    FISHEYE = "fisheye"

    @property
    def n_coefficients(self) -> int:
        """The coefficient count the registry stores for this model."""
        return _COUNTS[self]

    @property
    def is_fisheye(self) -> bool:
        return self is DistortionModel.FISHEYE

    @property
    def family(self) -> str:
        """``"fisheye"`` (``cv2.fisheye``) or ``"radtan"`` (``cv2.projectPoints``)."""
        return "fisheye" if self.is_fisheye else "radtan"

    def accepts(self, n: int) -> bool:
        """Whether an OpenCV vector of ``n`` coefficients is one of this model."""
        if self is DistortionModel.RADTAN5:
            return n in (0, 4, 5)
        return n == self.n_coefficients

    @classmethod
    def radtan(cls, n: int) -> DistortionModel:
        """The radial-tangential model of an OpenCV vector of ``n`` coefficients."""
        for m in (cls.RADTAN5, cls.RADTAN8, cls.RADTAN12, cls.RADTAN14):
            if m.accepts(n):
                return m
        raise InvalidInput(
            f"radtan distortion has {n} coefficients, expected one of {RADTAN_LENGTHS}"
        )


_COUNTS = {
    DistortionModel.RADTAN5: 5,
    DistortionModel.RADTAN8: 8,
    DistortionModel.RADTAN12: 12,
    DistortionModel.RADTAN14: 14,
    DistortionModel.FISHEYE: 4,
}
