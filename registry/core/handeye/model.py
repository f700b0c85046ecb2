"""Inputs of the hand-eye solve: the setup, per-view observations, camera and robot noise.

The solver works on one generic equation for both setups, ``A_i @ X @ B_i = Y`` for every view
``i``, with ``B_i = T_cam_target_i`` (target pose from PnP) and

- eye-in-hand: ``A_i = T_base_flange_i``, ``X = T_flange_cam``, ``Y = T_base_target`` (board fixed
  in the cell);
- eye-to-hand: ``A_i = T_flange_base_i`` (the inverted robot pose), ``X = T_base_cam``,
  ``Y = T_flange_target`` (board carried by the robot).

``A``, ``B``, ``X``, ``Y`` are plain (4, 4) arrays, metres, inside the numeric modules; the entry
point :func:`registry.core.handeye.solve.solve_hand_eye` takes and returns framed transforms.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from registry.core.camera import CameraModel
from registry.core.frames import inv_T
from registry.core.mount import Setup
from registry.errors import InvalidInput

__all__ = ["Camera", "RobotNoise", "Setup", "ViewObservation", "as_pinhole", "robot_side"]

Array = NDArray[np.float64]


def robot_side(setup: Setup, T_base_flange: Array) -> Array:
    """The generic ``A_i`` (N, 4, 4) from robot poses ``T_base_flange`` (N, 4, 4), metres."""
    if setup is Setup.EYE_IN_HAND:
        return np.array(T_base_flange, dtype=np.float64)
    return np.array([inv_T(T) for T in T_base_flange])


@dataclass(frozen=True)
class RobotNoise:
    """Stated robot pose noise: per-axis standard deviation of translation (mm) and rotation (deg).

    The noise acts on each reported ``T_base_flange`` in the flange frame. Values below
    ``1e-4`` are floored so the refinement prior stays finite (a perfect robot does not exist).
    """

    sigma_mm: float = 0.1
    sigma_deg: float = 0.02

    def __post_init__(self) -> None:
        for name, value in (("sigma_mm", self.sigma_mm), ("sigma_deg", self.sigma_deg)):
            if not np.isfinite(value) or value < 0:
                raise InvalidInput(f"robot noise {name} = {value!r}: expected a finite value >= 0")

    @property
    def sigma_m(self) -> float:
        return max(self.sigma_mm, 1e-4) / 1000.0

    @property
    def sigma_rad(self) -> float:
        return float(np.radians(max(self.sigma_deg, 1e-4)))


@dataclass(frozen=True, eq=False)
class Camera:
    """Pinhole camera: ``K`` (3, 3) in px and OpenCV radial-tangential ``dist`` (0, 4, 5, 8 or
    12 coefficients: k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4]]])."""

    K: Array
    dist: Array = field(default_factory=lambda: np.zeros(5))

    def __post_init__(self) -> None:
        K = np.array(self.K, dtype=np.float64)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise InvalidInput(
                f"camera matrix K must be a finite (3, 3) array with fx, fy > 0, got {K.tolist()}"
            )
        d = np.array(self.dist, dtype=np.float64).reshape(-1)
        if d.size not in (0, 4, 5, 8, 12) or not np.all(np.isfinite(d)):
            raise InvalidInput(
                f"distortion has {d.size} coefficients {d.tolist()}: expected 0, 4, 5, 8 or 12 "
                "finite OpenCV radial-tangential coefficients"
            )
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", np.concatenate([d, np.zeros(12 - d.size)]))

    @classmethod
    def from_model(cls, model: CameraModel) -> Camera:
        """The numeric camera of a radial-tangential ``model`` with up to 12 coefficients (a
        fisheye or a 14-coefficient model goes through :func:`as_pinhole`)."""
        if model.is_fisheye or model.dist.size > 12:
            raise InvalidInput(
                f"a {model.model.value} camera has no vectorised projection: expected radtan "
                "with at most 12 coefficients (use as_pinhole)"
            )
        return cls(model.K, model.dist)


@dataclass(frozen=True, eq=False)
class ViewObservation:
    """One view of the target.

    ``T_cam_target`` (4, 4), metres: target pose from PnP. Optionally the detected corners:
    ``uv`` (N, 2) px and their board coordinates ``P_target`` (N, 3) m, used for reprojection
    residuals and the refinement (both or neither).
    """

    T_cam_target: Array
    uv: Array | None = None
    P_target: Array | None = None

    @classmethod
    def make(
        cls, T_cam_target: ArrayLike, uv: ArrayLike | None = None, P_target: ArrayLike | None = None
    ) -> ViewObservation:
        """Build from array-likes, checking shapes."""
        T = np.array(T_cam_target, dtype=np.float64)
        if uv is None or P_target is None:
            if (uv is None) != (P_target is None):
                raise InvalidInput(
                    "give both corner pixels uv and board points P_target, or neither"
                )
            return cls(T)
        uv_a = np.array(uv, dtype=np.float64).reshape(-1, 2)
        P_a = np.array(P_target, dtype=np.float64).reshape(-1, 3)
        if len(uv_a) != len(P_a):
            raise InvalidInput(
                f"view has {len(uv_a)} corner pixels but {len(P_a)} board points: expected equal"
            )
        return cls(T, uv_a, P_a)

    @property
    def n_corners(self) -> int | None:
        return None if self.uv is None else len(self.uv)


def as_pinhole(
    camera: Camera | CameraModel, observations: list[ViewObservation | None]
) -> tuple[Camera, list[ViewObservation | None]]:
    """A :class:`Camera` the vectorised projection handles, with observations to match.

    A radial-tangential :class:`CameraModel` with up to 12 coefficients maps directly. Other
    models (fisheye, 14-coefficient tilted) are handled by undistorting the corner pixels to an
    ideal pinhole camera with the same K (``uv' = K @ undistort(uv)``), so residuals stay in
    pixels of about the same size near the image centre.
    """
    if isinstance(camera, Camera):
        return camera, observations
    if not camera.is_fisheye and camera.dist.size <= 12:
        return Camera.from_model(camera), observations
    K = np.array(camera.K)
    out: list[ViewObservation | None] = []
    for obs in observations:
        if obs is None or obs.uv is None:
            out.append(obs)
            continue
        xy = camera.undistort_points(obs.uv)
        uv = xy @ K[:2, :2].T + K[:2, 2]
        out.append(ViewObservation(obs.T_cam_target, uv, obs.P_target))
    return Camera(K, np.zeros(5)), out
