"""Rotation conversions, named ``<output>_from_<input>`` and read right to left.

Rotations are active, right-handed, acting on column vectors. Quaternions always name their order:
``q_wxyz`` (scalar first: ABB, Eigen's constructor) or ``q_xyzw`` (scalar last: ROS, SciPy).
Euler angles name their axis ``order`` (e.g. ``"ZYX"``) and whether the axes are ``intrinsic``
(rotating, each about the already-rotated axis: Z, Y', X'') or extrinsic (fixed, about the
original axes); ``R = R_1(a_1) @ R_2(a_2) @ R_3(a_3)`` for intrinsic order ``1 2 3``. Angles are
radians unless ``degrees=True``.

The arithmetic is SciPy's ``Rotation``; this module pins its conventions and validates inputs.
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from registry.errors import InvalidInput

__all__ = [
    "R_from_euler",
    "R_from_q_wxyz",
    "R_from_q_xyzw",
    "R_from_rotvec",
    "euler_from_R",
    "q_wxyz_from_R",
    "q_xyzw_from_R",
    "rotvec_from_R",
]

QUATERNION_NORM_TOL = 1e-3
"""A quaternion whose norm differs from 1 by more than this is refused, not normalised: it is
almost always a misread field (wrong column, wrong units), not round-off."""

_AXES = set("XYZ")


def _vec(v: ArrayLike, n: int, name: str) -> NDArray[np.float64]:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (n,):
        raise InvalidInput(f"{name} must have {n} values, got shape {np.shape(v)}")
    if not np.all(np.isfinite(a)):
        raise InvalidInput(f"{name} contains NaN or infinity: {a.tolist()}")
    return a


def _unit_quaternion(q: NDArray[np.float64], name: str) -> NDArray[np.float64]:
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > QUATERNION_NORM_TOL:
        raise InvalidInput(
            f"{name} {q.tolist()} has norm {norm:.6f}, expected a unit quaternion "
            f"(|norm - 1| <= {QUATERNION_NORM_TOL})"
        )
    return q / norm


def _R(rot: Rotation) -> NDArray[np.float64]:
    return np.asarray(rot.as_matrix(), dtype=np.float64)


def R_from_rotvec(rotvec: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix (3, 3) from a rotation vector (3,): axis * angle, radians (UR rx ry rz)."""
    return _R(Rotation.from_rotvec(_vec(rotvec, 3, "rotation vector")))


def rotvec_from_R(R: ArrayLike) -> NDArray[np.float64]:
    """Rotation vector (3,), radians, angle in [0, pi], from a rotation matrix (3, 3)."""
    return np.asarray(Rotation.from_matrix(np.asarray(R, dtype=np.float64)).as_rotvec())


def R_from_q_wxyz(q_wxyz: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix from a unit quaternion in scalar-first order ``(w, x, y, z)``."""
    q = _unit_quaternion(_vec(q_wxyz, 4, "quaternion (w, x, y, z)"), "quaternion (w, x, y, z)")
    return _R(Rotation.from_quat(q, scalar_first=True))


def R_from_q_xyzw(q_xyzw: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix from a unit quaternion in scalar-last order ``(x, y, z, w)``."""
    q = _unit_quaternion(_vec(q_xyzw, 4, "quaternion (x, y, z, w)"), "quaternion (x, y, z, w)")
    return _R(Rotation.from_quat(q, scalar_first=False))


def _canonical(q: NDArray[np.float64], w_index: int) -> NDArray[np.float64]:
    # q and -q are the same rotation: return the one with w >= 0 so round trips are stable.
    return -q if q[w_index] < 0 else q


def q_wxyz_from_R(R: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` from a rotation matrix (3, 3)."""
    q = np.asarray(Rotation.from_matrix(np.asarray(R, dtype=np.float64)).as_quat(scalar_first=True))
    return _canonical(q, 0)


def q_xyzw_from_R(R: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion ``(x, y, z, w)`` with ``w >= 0`` from a rotation matrix (3, 3)."""
    q = np.asarray(Rotation.from_matrix(np.asarray(R, dtype=np.float64)).as_quat())
    return _canonical(q, 3)


def _seq(order: str, intrinsic: bool) -> str:
    if len(order) != 3 or not set(order.upper()) <= _AXES:
        raise InvalidInput(f"Euler order {order!r} must be three of X, Y, Z (e.g. 'ZYX', 'XYZ')")
    up = order.upper()
    if up[0] == up[1] or up[1] == up[2]:
        raise InvalidInput(f"Euler order {order!r} repeats an axis in consecutive positions")
    # SciPy: upper case = intrinsic, lower case = extrinsic.
    return up if intrinsic else up.lower()


def R_from_euler(
    angles: ArrayLike, order: str, *, intrinsic: bool, degrees: bool = False
) -> NDArray[np.float64]:
    """Rotation matrix from three Euler angles about ``order`` axes.

    ``angles[i]`` is the angle about axis ``order[i]``. Intrinsic ``"ZYX"`` with angles
    ``(A, B, C)`` is KUKA's A, B, C; extrinsic ``"XYZ"`` with ``(W, P, R)`` is Fanuc's W, P, R.
    """
    a = _vec(angles, 3, f"Euler angles ({order})")
    return _R(Rotation.from_euler(_seq(order, intrinsic), a, degrees=degrees))


def euler_from_R(
    R: ArrayLike, order: str, *, intrinsic: bool, degrees: bool = False
) -> NDArray[np.float64]:
    """Euler angles (3,) about ``order`` axes from a rotation matrix; inverse of
    :func:`R_from_euler` away from gimbal lock."""
    rot = Rotation.from_matrix(np.asarray(R, dtype=np.float64))
    seq = _seq(order, intrinsic)
    with warnings.catch_warnings():
        # At gimbal lock SciPy sets the third angle to 0 and warns; the angles it returns still
        # reproduce R exactly, which is all a conversion owes its caller.
        warnings.filterwarnings("ignore", "Gimbal lock detected", UserWarning)
        return np.asarray(rot.as_euler(seq, degrees=degrees))
