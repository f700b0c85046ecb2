"""Pinhole camera model: K, OpenCV distortion (radial-tangential 5/8/12/14 or fisheye 4), size.

Pixel convention (OpenCV): the centre of pixel (0, 0) is at (0, 0); ``u`` grows to the right,
``v`` down. Points are in the camera optical frame ``cam`` (+z out of the lens, +x right, +y
down), metres. Normalised coordinates are ``(x/z, y/z)`` before distortion.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from registry.core.frames import FramedTransform
from registry.errors import InvalidInput

__all__ = [
    "RADTAN_LENGTHS",
    "CameraModel",
    "DistortionFamily",
]

RADTAN_LENGTHS = (5, 8, 12, 14)
"""Accepted lengths of OpenCV radial-tangential coefficient vectors."""

_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-13)


class DistortionFamily(StrEnum):
    """The projection family of a camera's distortion (OpenCV's two): radial-tangential with any
    of OpenCV's coefficient counts (0, 4, 5, 8, 12, 14) or the 4-coefficient fisheye.

    What the registry stores is the exact model with its count,
    :class:`registry.core.distortion.DistortionModel` (radtan5 ... fisheye); its ``is_fisheye``
    picks the family."""

    RADTAN = "radtan"
    """``(k1, k2, p1, p2[, k3[, k4, k5, k6[, s1..s4[, tx, ty]]]])``: cv2.projectPoints."""
    FISHEYE = "fisheye"
    """``(k1, k2, k3, k4)``: cv2.fisheye.projectPoints (equidistant)."""


def _as_points(P: ArrayLike, dim: int, name: str) -> NDArray[np.float64]:
    A = np.asarray(P, dtype=np.float64)
    if A.ndim == 1 and A.shape == (dim,):
        A = A[None, :]
    if A.ndim != 2 or A.shape[1] != dim:
        raise InvalidInput(f"{name} has shape {A.shape}, expected (N, {dim})")
    if not np.all(np.isfinite(A)):
        raise InvalidInput(f"{name} contains NaN or infinity")
    return A


@dataclass(frozen=True, eq=False)
class CameraModel:
    """Intrinsics of one camera.

    ``K`` (3, 3) px, ``dist`` (n,) OpenCV coefficients for ``model``, ``image_size`` (width,
    height) px. Frozen; arrays are copied and made read-only.
    """

    K: NDArray[np.float64]
    dist: NDArray[np.float64]
    image_size: tuple[int, int]
    model: DistortionFamily = DistortionFamily.RADTAN
    _dist_cv: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        K = np.array(self.K, dtype=np.float64)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)):
            raise InvalidInput(f"camera matrix K has shape {K.shape}, expected finite (3, 3)")
        if K[0, 0] <= 0 or K[1, 1] <= 0 or np.any(K[2] != (0.0, 0.0, 1.0)) or K[1, 0] != 0:
            raise InvalidInput(
                "camera matrix K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, "
                f"got {K.tolist()}"
            )
        model = DistortionFamily(self.model)
        d = np.array(self.dist, dtype=np.float64).ravel()
        if not np.all(np.isfinite(d)):
            raise InvalidInput("distortion coefficients contain NaN or infinity")
        if model is DistortionFamily.RADTAN and d.size not in (0, *RADTAN_LENGTHS):
            raise InvalidInput(
                f"radtan distortion has {d.size} coefficients, expected one of {RADTAN_LENGTHS}"
            )
        if model is DistortionFamily.FISHEYE and d.size != 4:
            raise InvalidInput(f"fisheye distortion has {d.size} coefficients, expected 4")
        w, h = (int(x) for x in self.image_size)
        if w <= 0 or h <= 0:
            raise InvalidInput(
                f"image size must be positive (width, height), got {self.image_size}"
            )
        if d.size == 0:
            d = np.zeros(5)
        K.setflags(write=False)
        d.setflags(write=False)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", d)
        object.__setattr__(self, "model", model)
        object.__setattr__(self, "image_size", (w, h))
        object.__setattr__(self, "_dist_cv", d.copy())

    # -- accessors --------------------------------------------------------------------------
    @property
    def fx(self) -> float:
        """Focal length along u, px."""
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        """Focal length along v, px."""
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        """Principal point u, px."""
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        """Principal point v, px."""
        return float(self.K[1, 2])

    @property
    def width(self) -> int:
        """Image width, px."""
        return self.image_size[0]

    @property
    def height(self) -> int:
        """Image height, px."""
        return self.image_size[1]

    def with_focal_scale(self, scale: float) -> CameraModel:
        """The same camera with fx, fy multiplied by ``scale`` (e.g. thermal drift)."""
        K = self.K.copy()
        K[0, 0] *= scale
        K[1, 1] *= scale
        return CameraModel(K, self.dist, self.image_size, self.model)

    # -- projection -------------------------------------------------------------------------
    def project(self, P_cam: ArrayLike) -> NDArray[np.float64]:
        """Project points (N, 3) m in ``cam`` to pixels (N, 2); raises if a point has z <= 0."""
        P = _as_points(P_cam, 3, "P_cam")
        if P.shape[0] and np.any(P[:, 2] <= 0):
            raise InvalidInput("P_cam has points at or behind the camera (z <= 0)")
        return self._project(P, np.zeros(3), np.zeros(3))

    def project_target(
        self, P_target: ArrayLike, T_cam_target: FramedTransform
    ) -> NDArray[np.float64]:
        """Project target points (N, 3) m through ``T_cam_target`` to pixels (N, 2)."""
        if T_cam_target.parent != "cam":
            raise InvalidInput(f"expected a transform from 'cam', got {T_cam_target.name}")
        P = _as_points(P_target, 3, "P_target")
        return self.project(T_cam_target.apply(P))

    def _project(
        self, P: NDArray[np.float64], rvec: NDArray[np.float64], tvec: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        if P.shape[0] == 0:
            return np.zeros((0, 2))
        if self.model is DistortionFamily.FISHEYE:
            uv, _ = cv2.fisheye.projectPoints(
                P.reshape(-1, 1, 3), rvec.reshape(3, 1), tvec.reshape(3, 1), self.K, self._dist_cv
            )
        else:
            uv, _ = cv2.projectPoints(P, rvec, tvec, self.K, self._dist_cv)
        return np.asarray(uv, dtype=np.float64).reshape(-1, 2)

    def distort_normalized(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Pixels (N, 2) of normalised undistorted coordinates ``xy`` (N, 2) (z = 1 rays)."""
        A = _as_points(xy, 2, "xy")
        return self._project(np.column_stack([A, np.ones(len(A))]), np.zeros(3), np.zeros(3))

    def undistort_points(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Normalised undistorted coordinates (N, 2) of pixels ``uv`` (N, 2).

        The exact inverse of :meth:`distort_normalized` (iterated to convergence, not OpenCV's
        default of 5 iterations): round trip error below 1e-9 px in the image.
        """
        A = _as_points(uv, 2, "uv")
        if A.shape[0] == 0:
            return np.zeros((0, 2))
        src = A.reshape(-1, 1, 2)
        if self.model is DistortionFamily.FISHEYE:
            out = cv2.fisheye.undistortPoints(
                src, self.K, self._dist_cv, None, None, None, _UNDISTORT_CRITERIA
            )
        else:
            out = cv2.undistortPoints(
                src, self.K, self._dist_cv, None, None, None, _UNDISTORT_CRITERIA
            )
        return np.asarray(out, dtype=np.float64).reshape(-1, 2)

    def undistort_image(self, image: NDArray[Any]) -> NDArray[Any]:
        """The image re-sampled to the same K without distortion (bilinear)."""
        size = self.image_size
        if self.model is DistortionFamily.FISHEYE:
            m1, m2 = cv2.fisheye.initUndistortRectifyMap(
                self.K, self._dist_cv, np.eye(3), self.K, size, cv2.CV_32FC1
            )
        else:
            m1, m2 = cv2.initUndistortRectifyMap(
                self.K, self._dist_cv, np.eye(3), self.K, size, cv2.CV_32FC1
            )
        return np.asarray(cv2.remap(image, m1, m2, cv2.INTER_LINEAR))

    # -- serialisation ----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able form: ``K`` rows, ``dist``, ``model``, ``image_size`` [w, h]."""
        return {
            "K": self.K.tolist(),
            "dist": self.dist.tolist(),
            "model": self.model.value,
            "image_size": list(self.image_size),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CameraModel:
        """Inverse of :meth:`to_dict`; raises InvalidInput on missing keys."""
        try:
            size = data["image_size"]
            return cls(
                np.asarray(data["K"], dtype=np.float64),
                np.asarray(data.get("dist", []), dtype=np.float64),
                (int(size[0]), int(size[1])),
                DistortionFamily(data.get("model", "radtan")),
            )
        except (KeyError, TypeError, IndexError, ValueError) as exc:
            if isinstance(exc, InvalidInput):
                raise
            raise InvalidInput(
                f"camera dict is malformed ({exc!r}): expected keys K (3x3), dist, model "
                "(radtan|fisheye), image_size [width, height]"
            ) from exc
