"""The one camera model: K, the exact OpenCV distortion model and coefficients, the image size,
and every projection, undistortion and PnP entry point calwatch uses.

Pixel convention (OpenCV): the centre of pixel (0, 0) is at (0, 0); ``u`` grows to the right,
``v`` down. Points are in the camera optical frame ``cam`` (+z out of the lens, +x right, +y
down), metres. Normalised coordinates are ``(x/z, y/z)`` before distortion.

The lens families are OpenCV's two: radial-tangential (``cv2.projectPoints``, 0/4/5/8/12/14
coefficients) and the 4-coefficient fisheye (``cv2.fisheye``, equidistant). Four coefficients
are ambiguous (radtan ``k1, k2, p1, p2`` or fisheye ``k1..k4``): only :attr:`CameraModel.model`
says, so every caller goes through this class and none switches on the family itself.

OpenCV has no Levenberg-Marquardt pose refinement for the fisheye model (``solvePnPRefineLM``
is radtan only; ``cv2.fisheye.solvePnP`` minimises in undistorted normalised coordinates), so
:meth:`CameraModel.refine_pose` minimises the reprojection error in the image for both.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from registry.core.distortion import RADTAN_LENGTHS, DistortionModel
from registry.core.frames import FramedTransform
from registry.errors import InvalidInput

__all__ = ["RADTAN_LENGTHS", "CameraModel", "PnPSolution"]

Array = NDArray[np.float64]

_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-13)
_LM_ITERATIONS = 50
_LM_STEP_TOL = 1e-12
_FAMILIES = ("radtan", "fisheye")
"""The family names of :meth:`CameraModel.to_dict` (``radtan``: the model follows the count)."""


def _as_points(P: ArrayLike, dim: int, name: str) -> Array:
    A = np.asarray(P, dtype=np.float64)
    if A.ndim == 1 and A.shape == (dim,):
        A = A[None, :]
    if A.ndim == 3 and A.shape[1] == 1:  # OpenCV's (N, 1, dim)
        A = A.reshape(-1, A.shape[2])
    if A.ndim != 2 or A.shape[1] != dim:
        raise InvalidInput(f"{name} has shape {A.shape}, expected (N, {dim})")
    if not np.all(np.isfinite(A)):
        raise InvalidInput(f"{name} contains NaN or infinity")
    return A


def _model_of(model: DistortionModel | str | None, n: int) -> DistortionModel:
    if model is None or model == "radtan":
        return DistortionModel.radtan(n)
    try:
        m = DistortionModel(model)  # "fisheye" is both a family and a model
    except ValueError as exc:
        names = ", ".join([*_FAMILIES, *(m.value for m in DistortionModel)])
        raise InvalidInput(f"distortion model {model!r} is not one of {names}") from exc
    if not m.accepts(n):
        want = "0, 4 or 5" if m is DistortionModel.RADTAN5 else str(m.n_coefficients)
        raise InvalidInput(f"{m.value} distortion has {n} coefficients, expected {want}")
    return m


@dataclass(frozen=True)
class PnPSolution:
    """A pose from PnP: ``T`` (``T_cam_<child>``), ``residuals_px`` (N, 2) projected - observed,
    and their RMS, px."""

    T: FramedTransform
    residuals_px: Array = field(repr=False)

    @property
    def rms_px(self) -> float:
        r = self.residuals_px
        return float(np.sqrt(np.mean(np.sum(r**2, axis=1)))) if len(r) else 0.0


class CameraModel:
    """Intrinsics of one camera.

    ``K`` (3, 3) px, ``dist`` (n,) OpenCV coefficients of ``model``, ``image_size`` (width,
    height) px. ``model`` ``None``: radial-tangential of ``len(dist)`` coefficients (a fisheye
    must say so); also the family names ``"radtan"`` / ``"fisheye"``. Immutable; arrays are
    copied and made read-only; an empty ``dist`` becomes five zeros.
    """

    __slots__ = ("K", "dist", "image_size", "model")
    K: Array
    dist: Array
    image_size: tuple[int, int]
    model: DistortionModel

    def __init__(
        self,
        K: ArrayLike,
        dist: ArrayLike,
        image_size: tuple[int, int],
        model: DistortionModel | str | None = None,
    ) -> None:
        Km = np.array(K, dtype=np.float64)
        if Km.shape != (3, 3) or not np.all(np.isfinite(Km)):
            raise InvalidInput(f"camera matrix K has shape {Km.shape}, expected finite (3, 3)")
        if Km[0, 0] <= 0 or Km[1, 1] <= 0 or np.any(Km[2] != (0.0, 0.0, 1.0)) or Km[1, 0] != 0:
            raise InvalidInput(
                "camera matrix K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, "
                f"got {Km.tolist()}"
            )
        d = np.array(dist, dtype=np.float64).ravel()
        if not np.all(np.isfinite(d)):
            raise InvalidInput("distortion coefficients contain NaN or infinity")
        m = _model_of(model, d.size)
        try:
            w, h = (int(x) for x in image_size)
        except (TypeError, ValueError) as exc:
            raise InvalidInput(
                f"image size must be (width, height) px, got {image_size!r}"
            ) from exc
        if w <= 0 or h <= 0:
            raise InvalidInput(f"image size must be positive (width, height), got {image_size}")
        if d.size == 0:
            d = np.zeros(5)
        Km.setflags(write=False)
        d.setflags(write=False)
        for name, value in (("K", Km), ("dist", d), ("image_size", (w, h)), ("model", m)):
            object.__setattr__(self, name, value)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"CameraModel is immutable: cannot set {name}")

    def __reduce__(self) -> tuple[type[CameraModel], tuple[Any, ...]]:
        return (CameraModel, (self.K, self.dist, self.image_size, self.model))

    def __repr__(self) -> str:
        return (
            f"CameraModel(K={self.K.tolist()}, dist={self.dist.tolist()}, "
            f"image_size={self.image_size}, model={self.model.value})"
        )

    def same_as(self, other: CameraModel) -> bool:
        """Whether ``other`` is the same camera: K, model, coefficients and size all equal."""
        return (
            self.model is other.model
            and self.image_size == other.image_size
            and np.array_equal(self.K, other.K)
            and np.array_equal(self.dist, other.dist)
        )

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

    @property
    def is_fisheye(self) -> bool:
        return self.model.is_fisheye

    def with_focal_scale(self, scale: float) -> CameraModel:
        """The same camera with fx, fy multiplied by ``scale`` (e.g. thermal drift)."""
        K = self.K.copy()
        K[0, 0] *= scale
        K[1, 1] *= scale
        return CameraModel(K, self.dist, self.image_size, self.model)

    def with_image_size(self, image_size: tuple[int, int]) -> CameraModel:
        """The same lens with another image size (e.g. a crop whose K was shifted by the caller)."""
        return CameraModel(self.K, self.dist, image_size, self.model)

    # -- projection -------------------------------------------------------------------------
    def _cv(self, P: Array, rvec: Array, tvec: Array, jacobian: bool) -> tuple[Array, Array | None]:
        """OpenCV's projection of ``P`` (N, 3) through ``rvec``, ``tvec``; with ``jacobian`` also
        ``d uv / d (rvec, tvec)`` (2N, 6)."""
        r = np.ascontiguousarray(rvec, dtype=np.float64).reshape(3, 1)
        t = np.ascontiguousarray(tvec, dtype=np.float64).reshape(3, 1)
        if P.shape[0] == 0:
            return np.zeros((0, 2)), np.zeros((0, 6))
        if self.model.is_fisheye:
            uv, J = cv2.fisheye.projectPoints(
                np.ascontiguousarray(P).reshape(-1, 1, 3), r, t, self.K, self.dist
            )
            # Jacobian columns: f (2), c (2), k (4), rvec (3), tvec (3), skew (1).
            Jp = np.asarray(J, np.float64)[:, 8:14] if jacobian else None
        else:
            uv, J = cv2.projectPoints(np.ascontiguousarray(P), r, t, self.K, self.dist)
            # Jacobian columns: rvec (3), tvec (3), f (2), c (2), distortion (n).
            Jp = np.asarray(J, np.float64)[:, 0:6] if jacobian else None
        return np.asarray(uv, dtype=np.float64).reshape(-1, 2), Jp

    def project(self, P_cam: ArrayLike) -> Array:
        """Project points (N, 3) m in ``cam`` to pixels (N, 2); raises if a point has z <= 0."""
        P = _as_points(P_cam, 3, "P_cam")
        if P.shape[0] and np.any(P[:, 2] <= 0):
            raise InvalidInput("P_cam has points at or behind the camera (z <= 0)")
        return self._cv(P, np.zeros(3), np.zeros(3), False)[0]

    def project_target(self, P_target: ArrayLike, T_cam_target: FramedTransform) -> Array:
        """Project target points (N, 3) m through ``T_cam_target`` to pixels (N, 2)."""
        if T_cam_target.parent != "cam":
            raise InvalidInput(f"expected a transform from 'cam', got {T_cam_target.name}")
        P = _as_points(P_target, 3, "P_target")
        return self.project(T_cam_target.apply(P))

    def project_posed(self, P_obj: ArrayLike, rvec: ArrayLike, tvec: ArrayLike) -> Array:
        """Pixels (N, 2) of object points ``P_obj`` (N, 3) m posed by ``rvec`` (Rodrigues, rad),
        ``tvec`` (m) in ``cam``: OpenCV's projection, points behind the camera not refused (an
        overlay of a recorded pose draws what OpenCV draws)."""
        P = _as_points(P_obj, 3, "P_obj")
        r, t = np.asarray(rvec, np.float64), np.asarray(tvec, np.float64)
        if r.size != 3 or t.size != 3:
            raise InvalidInput(f"rvec and tvec must have 3 elements, got {r.size} and {t.size}")
        return self._cv(P, r, t, False)[0]

    def project_pose(self, P_obj: ArrayLike, T_cam_obj: FramedTransform) -> Array:
        """Pixels (N, 2) of ``P_obj`` (N, 3) m in the child frame of ``T_cam_obj``, as
        :meth:`project_posed` (not refusing points behind the camera)."""
        if T_cam_obj.parent != "cam":
            raise InvalidInput(f"expected a transform from 'cam', got {T_cam_obj.name}")
        rvec, _ = cv2.Rodrigues(np.ascontiguousarray(T_cam_obj.R))
        return self.project_posed(P_obj, rvec, T_cam_obj.t)

    def point_jacobian(self, P_cam: ArrayLike) -> NDArray[np.float64]:
        """``d uv / d p_cam`` (N, 2, 3), px/m, of camera-frame points ``P_cam`` (N, 3), lens
        included (the derivative w.r.t. ``tvec`` at ``rvec = tvec = 0``)."""
        P = _as_points(P_cam, 3, "P_cam")
        _, J = self._cv(P, np.zeros(3), np.zeros(3), True)
        assert J is not None
        return J[:, 3:6].reshape(-1, 2, 3)

    def distort_normalized(self, xy: ArrayLike) -> Array:
        """Pixels (N, 2) of normalised undistorted coordinates ``xy`` (N, 2) (z = 1 rays)."""
        A = _as_points(xy, 2, "xy")
        P = np.column_stack([A, np.ones(len(A))])
        return self._cv(P, np.zeros(3), np.zeros(3), False)[0]

    def undistort_points(self, uv: ArrayLike) -> Array:
        """Normalised undistorted coordinates (N, 2) of pixels ``uv`` (N, 2).

        The exact inverse of :meth:`distort_normalized` (iterated to convergence, not OpenCV's
        default of 5 iterations): round trip error below 1e-9 px in the image.
        """
        A = _as_points(uv, 2, "uv")
        if A.shape[0] == 0:
            return np.zeros((0, 2))
        src = A.reshape(-1, 1, 2)
        undistort = cv2.fisheye.undistortPoints if self.model.is_fisheye else cv2.undistortPoints
        out = undistort(src, self.K, self.dist, None, None, None, _UNDISTORT_CRITERIA)
        return np.asarray(out, dtype=np.float64).reshape(-1, 2)

    def undistort_image(self, image: NDArray[Any]) -> NDArray[Any]:
        """The image re-sampled to the same K without distortion (bilinear)."""
        size = self.image_size
        init = (
            cv2.fisheye.initUndistortRectifyMap
            if self.model.is_fisheye
            else cv2.initUndistortRectifyMap
        )
        m1, m2 = init(self.K, self.dist, np.eye(3), self.K, size, cv2.CV_32FC1)
        return np.asarray(cv2.remap(image, m1, m2, cv2.INTER_LINEAR))

    # -- pose -------------------------------------------------------------------------------
    def pnp_inputs(self, uv: ArrayLike) -> tuple[Array, Array, Array]:
        """``(points, K, dist)`` to hand OpenCV's PnP initialisers (IPPE, SQPnP): the pixels with
        the camera for radtan; for fisheye, the undistorted normalised coordinates (N, 2) with
        ``K = I`` and no distortion (the initialisers know only the radtan model)."""
        A = _as_points(uv, 2, "uv")
        if not self.model.is_fisheye:
            return A, np.asarray(self.K), np.asarray(self.dist)
        return self.undistort_points(A), np.eye(3), np.zeros(0)

    def refine_pose(
        self, P_obj: ArrayLike, uv: ArrayLike, rvec: ArrayLike, tvec: ArrayLike
    ) -> tuple[Array, Array]:
        """``(rvec, tvec)`` (3, 1) minimising the reprojection error of ``P_obj`` (N, 3) against
        ``uv`` (N, 2) in the image (px), Levenberg-Marquardt from ``rvec``, ``tvec``."""
        P = _as_points(P_obj, 3, "P_obj")
        q = _as_points(uv, 2, "uv")
        r0 = np.array(rvec, dtype=np.float64).reshape(3, 1)
        t0 = np.array(tvec, dtype=np.float64).reshape(3, 1)
        if not self.model.is_fisheye:
            r, t = cv2.solvePnPRefineLM(P, q, self.K, self.dist, r0, t0)
            return np.asarray(r, np.float64).reshape(3, 1), np.asarray(t, np.float64).reshape(3, 1)
        x = np.concatenate([r0.ravel(), t0.ravel()])
        target = q.ravel()
        proj, J = self._cv(P, x[:3], x[3:], True)
        res = target - proj.ravel()
        cost = float(res @ res)
        lam = 1e-3
        for _ in range(_LM_ITERATIONS):
            assert J is not None
            A = J.T @ J
            try:
                step = np.linalg.solve(A + lam * np.diag(np.diag(A)), J.T @ res)
            except np.linalg.LinAlgError:  # unobservable pose: the caller's conditioning says so
                break
            x_new = x + step
            proj_new, J_new = self._cv(P, x_new[:3], x_new[3:], True)
            r_new = target - proj_new.ravel()
            cost_new = float(r_new @ r_new)
            if cost_new <= cost:
                x, J, res, cost, lam = x_new, J_new, r_new, cost_new, max(lam / 10.0, 1e-12)
                if np.linalg.norm(step) <= _LM_STEP_TOL * (1.0 + np.linalg.norm(x)):
                    break
            else:
                lam *= 10.0
                if lam > 1e12:
                    break
        return x[:3].reshape(3, 1), x[3:].reshape(3, 1)

    def solve_pnp(
        self,
        P_obj: ArrayLike,
        uv: ArrayLike,
        guess: FramedTransform | None = None,
        *,
        child: str = "obj",
    ) -> PnPSolution:
        """``T_cam_<child>`` from object points ``P_obj`` (N, 3) m and their pixels ``uv`` (N, 2)
        px, N >= 4: SQPnP (on undistorted normalised points for a fisheye) or ``guess`` as the
        start, then :meth:`refine_pose` in the image. Raises :class:`InvalidInput` when no pose
        is found."""
        P = _as_points(P_obj, 3, "P_obj")
        q = _as_points(uv, 2, "uv")
        if len(P) != len(q):
            raise InvalidInput(f"{len(P)} object points but {len(q)} pixels: expected equal")
        if len(P) < 4:
            raise InvalidInput(f"PnP needs at least 4 points, got {len(P)}")
        if guess is not None:
            if guess.parent != "cam":
                raise InvalidInput(f"PnP guess must be a transform from 'cam', got {guess.name}")
            r0 = np.asarray(cv2.Rodrigues(np.ascontiguousarray(guess.R))[0], np.float64)
            t0 = guess.t.reshape(3, 1).astype(np.float64)
        else:
            q0, K0, d0 = self.pnp_inputs(q)
            ok, r_sq, t_sq = cv2.solvePnP(P, q0, K0, d0, flags=cv2.SOLVEPNP_SQPNP)
            if not ok:
                raise InvalidInput("PnP (SQPnP) found no pose for these points")
            r0, t0 = np.asarray(r_sq, np.float64), np.asarray(t_sq, np.float64)
        r, t = self.refine_pose(P, q, r0, t0)
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(t))):
            raise InvalidInput("PnP refinement diverged: no finite pose for these points")
        R, _ = cv2.Rodrigues(r)
        T = FramedTransform.from_R_t("cam", child, R, t.ravel())
        return PnPSolution(T, self.project_posed(P, r, t) - q)

    # -- serialisation ----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able form: ``K`` rows, ``dist``, ``model`` (the family, ``radtan`` or
        ``fisheye``: the count says which radtan), ``image_size`` [w, h]."""
        return {
            "K": self.K.tolist(),
            "dist": self.dist.tolist(),
            "model": self.model.family,
            "image_size": list(self.image_size),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CameraModel:
        """Inverse of :meth:`to_dict` (``model`` also one of the exact names, ``radtan8``...);
        raises InvalidInput on missing keys."""
        try:
            size = data["image_size"]
            return cls(
                np.asarray(data["K"], dtype=np.float64),
                np.asarray(data.get("dist", []), dtype=np.float64),
                (int(size[0]), int(size[1])),
                data.get("model", "radtan"),
            )
        except (KeyError, TypeError, IndexError, ValueError) as exc:
            if isinstance(exc, InvalidInput):
                raise
            raise InvalidInput(
                f"camera dict is malformed ({exc!r}): expected keys K (3x3), dist, model "
                "(radtan|fisheye|radtan5|radtan8|radtan12|radtan14), image_size [width, height]"
            ) from exc
