"""Robot pose formats: explicit, never guessed.

A robot controller reports the flange (or TCP) pose ``T_base_flange`` as a row of numbers whose
meaning depends on the vendor: which rotation representation, which Euler order, intrinsic or
extrinsic, degrees or radians, metres or millimetres. :class:`PoseFormat` names all of that, and
:func:`T_from_pose` / :func:`pose_from_T` convert one row to and from a 4x4 transform (metres).

Format names (``PoseFormat.from_name``):

=============================================  ======  ==========================================
name                                           values  meaning
=============================================  ======  ==========================================
``matrix``                                     16/12   4x4 (or its top 3x4) row-major
``franka``                                     16      4x4 column-major (Franka ``O_T_EE``)
``xyz-quat-wxyz``                              7       x y z qw qx qy qz
``xyz-quat-xyzw``                              7       x y z qx qy qz qw (ROS)
``xyz-rotvec``                                 6       x y z rx ry rz, rotation vector in radians
``xyz-euler-<ORDER>-<intrinsic|extrinsic>-<deg|rad>``
                                               6       x y z a1 a2 a3, ``a_i`` about ``ORDER[i]``
``ur``                                         6       Universal Robots: m, rotation vector (rad)
``kuka``                                       6       KUKA X Y Z A B C: mm, deg, A about Z,
                                                       B about Y', C about X'' (intrinsic ZYX)
``abb``                                        7       ABB x y z q1 q2 q3 q4: mm, q_wxyz
``fanuc``                                      6       Fanuc X Y Z W P R: mm, deg, W about fixed
                                                       X, P about fixed Y, R about fixed Z
=============================================  ======  ==========================================

Vendor presets carry the units their controllers report; generic formats have none, and the
caller must state them. An explicitly stated unit always wins (a KUKA export in metres exists).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from registry.core.frames import T_from_R_t, check_T
from registry.core.plausible import MAX_ROBOT_POSE_M, translation_problem
from registry.core.rotations import (
    R_from_euler,
    R_from_q_wxyz,
    R_from_q_xyzw,
    R_from_rotvec,
    euler_from_R,
    q_wxyz_from_R,
    q_xyzw_from_R,
    rotvec_from_R,
)
from registry.errors import InvalidInput, InvalidPoseFormat

__all__ = [
    "FORMAT_NAMES",
    "PoseFormat",
    "RotationRep",
    "T_from_pose",
    "Units",
    "pose_from_T",
    "poses_from_rows",
]


class Units(StrEnum):
    """Length unit of the translation part of a pose row."""

    M = "m"
    MM = "mm"

    @property
    def to_metres(self) -> float:
        return 1.0 if self is Units.M else 1e-3


class RotationRep(StrEnum):
    """How the rotation part of a pose row is written."""

    MATRIX = "matrix"
    MATRIX_COLUMN_MAJOR = "matrix-column-major"
    QUAT_WXYZ = "quat-wxyz"
    QUAT_XYZW = "quat-xyzw"
    ROTVEC = "rotvec"
    EULER = "euler"


@dataclass(frozen=True)
class PoseFormat:
    """A fully stated pose-row format; build one with :meth:`from_name`."""

    name: str
    rotation: RotationRep
    euler_order: str | None = None
    intrinsic: bool = True
    degrees: bool = False
    default_units: Units | None = None

    @property
    def n_values(self) -> int:
        """Numbers per pose row (a row-major matrix also accepts its top 12)."""
        return {
            RotationRep.MATRIX: 16,
            RotationRep.MATRIX_COLUMN_MAJOR: 16,
            RotationRep.QUAT_WXYZ: 7,
            RotationRep.QUAT_XYZW: 7,
        }.get(self.rotation, 6)

    @classmethod
    def from_name(cls, name: str) -> PoseFormat:
        """Parse a format name (see the module docstring); raises :class:`InvalidPoseFormat`."""
        key = name.strip().lower()
        if key in _PRESETS:
            return _PRESETS[key]
        m = _EULER_NAME.match(key)
        if m:
            order, kind, unit = m.group(1).upper(), m.group(2), m.group(3)
            if order[0] == order[1] or order[1] == order[2]:
                raise InvalidPoseFormat(
                    f"pose format {name!r}: Euler order {order!r} repeats an axis"
                )
            return cls(key, RotationRep.EULER, order, kind == "intrinsic", unit == "deg")
        raise InvalidPoseFormat(
            f"unknown pose format {name!r}: expected one of {', '.join(FORMAT_NAMES)} or "
            "xyz-euler-<ORDER>-<intrinsic|extrinsic>-<deg|rad> (e.g. xyz-euler-ZYX-intrinsic-deg)"
        )

    def units_or(self, units: Units | str | None) -> Units:
        """The stated ``units``, else this preset's own; a generic format without units fails."""
        if units is not None:
            try:
                return Units(units)
            except ValueError as exc:
                raise InvalidPoseFormat(f"unknown units {units!r}: expected 'm' or 'mm'") from exc
        if self.default_units is None:
            raise InvalidPoseFormat(
                f"pose format {self.name!r} has no units of its own: state them (m or mm)"
            )
        return self.default_units


_EULER_NAME = re.compile(r"^xyz-euler-([xyz]{3})-(intrinsic|extrinsic)-(deg|rad)$")

_PRESETS: dict[str, PoseFormat] = {
    "matrix": PoseFormat("matrix", RotationRep.MATRIX),
    "franka": PoseFormat("franka", RotationRep.MATRIX_COLUMN_MAJOR, default_units=Units.M),
    "xyz-quat-wxyz": PoseFormat("xyz-quat-wxyz", RotationRep.QUAT_WXYZ),
    "xyz-quat-xyzw": PoseFormat("xyz-quat-xyzw", RotationRep.QUAT_XYZW),
    "xyz-rotvec": PoseFormat("xyz-rotvec", RotationRep.ROTVEC),
    "ur": PoseFormat("ur", RotationRep.ROTVEC, default_units=Units.M),
    "kuka": PoseFormat(
        "kuka", RotationRep.EULER, "ZYX", intrinsic=True, degrees=True, default_units=Units.MM
    ),
    "abb": PoseFormat("abb", RotationRep.QUAT_WXYZ, default_units=Units.MM),
    "fanuc": PoseFormat(
        "fanuc", RotationRep.EULER, "XYZ", intrinsic=False, degrees=True, default_units=Units.MM
    ),
}

FORMAT_NAMES: tuple[str, ...] = tuple(_PRESETS)
"""Every fixed format name; Euler formats are spelled out (see the module docstring)."""


def T_from_pose(
    values: ArrayLike, fmt: PoseFormat, units: Units | str | None = None
) -> NDArray[np.float64]:
    """4x4 ``T_base_flange`` (metres) from one pose row written in ``fmt`` with ``units``.

    Raises :class:`InvalidPoseFormat` when the row has the wrong number of values, non-finite
    values, a rotation that is not one (non-unit quaternion, non-orthonormal matrix) or a
    translation longer than any robot (:data:`~registry.core.plausible.MAX_ROBOT_POSE_M`).
    """
    scale = fmt.units_or(units).to_metres
    try:
        v = np.asarray(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InvalidPoseFormat(f"pose row is not numeric ({exc})") from exc
    allowed = (16, 12) if fmt.rotation is RotationRep.MATRIX else (fmt.n_values,)
    if v.size not in allowed:
        raise InvalidPoseFormat(
            f"pose row in format {fmt.name!r} has {v.size} values, expected "
            f"{' or '.join(map(str, allowed))}"
        )
    if not np.all(np.isfinite(v)):
        raise InvalidPoseFormat(f"pose row contains NaN or infinity: {v.tolist()}")
    try:
        T = _T_from_valid(v, fmt)
    except InvalidInput as exc:
        raise InvalidPoseFormat(f"pose row in format {fmt.name!r}: {exc}") from exc
    T[:3, 3] *= scale
    implausible = translation_problem(T[:3, 3], fmt.units_or(units).value, MAX_ROBOT_POSE_M)
    if implausible is not None:
        raise InvalidPoseFormat(f"pose row in format {fmt.name!r}: {implausible}")
    return T


def _T_from_valid(v: NDArray[np.float64], fmt: PoseFormat) -> NDArray[np.float64]:
    rep = fmt.rotation
    if rep is RotationRep.MATRIX:
        if v.size == 12:  # the top 3x4 block; the last row is implied
            v = np.concatenate([v, [0.0, 0.0, 0.0, 1.0]])
        return check_T(v.reshape(4, 4), "pose matrix")
    if rep is RotationRep.MATRIX_COLUMN_MAJOR:
        return check_T(v.reshape(4, 4).T, "pose matrix (column-major)")
    t, r = v[:3], v[3:]
    if rep is RotationRep.QUAT_WXYZ:
        R = R_from_q_wxyz(r)
    elif rep is RotationRep.QUAT_XYZW:
        R = R_from_q_xyzw(r)
    elif rep is RotationRep.ROTVEC:
        R = R_from_rotvec(r)
    else:
        assert fmt.euler_order is not None
        R = R_from_euler(r, fmt.euler_order, intrinsic=fmt.intrinsic, degrees=fmt.degrees)
    return T_from_R_t(R, t)


def pose_from_T(T: ArrayLike, fmt: PoseFormat, units: Units | str | None = None) -> list[float]:
    """One pose row in ``fmt`` and ``units`` from a 4x4 transform in metres; inverse of
    :func:`T_from_pose` (a 4x4 ``matrix`` row is written with all 16 values)."""
    M = check_T(T, "pose")
    scale = 1.0 / fmt.units_or(units).to_metres
    M[:3, 3] *= scale
    rep = fmt.rotation
    if rep is RotationRep.MATRIX:
        return [float(x) for x in M.reshape(-1)]
    if rep is RotationRep.MATRIX_COLUMN_MAJOR:
        return [float(x) for x in M.T.reshape(-1)]
    R = M[:3, :3]
    if rep is RotationRep.QUAT_WXYZ:
        r = q_wxyz_from_R(R)
    elif rep is RotationRep.QUAT_XYZW:
        r = q_xyzw_from_R(R)
    elif rep is RotationRep.ROTVEC:
        r = rotvec_from_R(R)
    else:
        assert fmt.euler_order is not None
        r = euler_from_R(R, fmt.euler_order, intrinsic=fmt.intrinsic, degrees=fmt.degrees)
    return [float(x) for x in np.concatenate([M[:3, 3], r])]


def poses_from_rows(
    rows: Sequence[ArrayLike], fmt: PoseFormat, units: Units | str | None = None
) -> list[NDArray[np.float64]]:
    """:func:`T_from_pose` over many rows; errors name the row index (0-based)."""
    out = []
    for i, row in enumerate(rows):
        try:
            out.append(T_from_pose(row, fmt, units))
        except InvalidPoseFormat as exc:
            raise InvalidPoseFormat(f"pose {i}: {exc}") from exc
    return out
