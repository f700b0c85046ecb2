"""Alternative readings of raw robot pose rows, for the rotation-convention diagnostic.

A file of pose rows declared in one format may really be in another: another Euler order,
intrinsic for extrinsic, radians for degrees, the other quaternion order, a column-major matrix.
:func:`alternative_readings` re-reads the same numbers every plausible other way, with the
declared units, and returns them keyed by format name for ``solve_hand_eye(alternatives=...)``.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from registry.core.poses import PoseFormat, RotationRep, Units, poses_from_rows
from registry.errors import InvalidPoseFormat

__all__ = ["EULER_ORDERS", "alternative_formats", "alternative_readings"]

Array = NDArray[np.float64]

EULER_ORDERS: tuple[str, ...] = tuple(
    "".join(p) for p in itertools.product("XYZ", repeat=3) if p[0] != p[1] and p[1] != p[2]
)
"""The 12 valid Euler orders: 6 Tait-Bryan (XYZ, ...) and 6 proper (ZYZ, ...)."""

_PRESET_ALIASES = {
    ("ZYX", True, True): "kuka",
    ("XYZ", False, True): "fanuc",
}


def _euler_name(order: str, intrinsic: bool, degrees: bool) -> str:
    kind = "intrinsic" if intrinsic else "extrinsic"
    return f"xyz-euler-{order}-{kind}-{'deg' if degrees else 'rad'}"


def alternative_formats(fmt: PoseFormat) -> dict[str, PoseFormat]:
    """Other formats with the same number of values as ``fmt`` that a file could really be in.

    Names are format names; an Euler reading equal to a vendor preset's rotation says so
    (``"xyz-euler-ZYX-intrinsic-deg (kuka)"``).
    """
    out: dict[str, PoseFormat] = {}
    rep = fmt.rotation
    if rep is RotationRep.EULER or (rep is RotationRep.ROTVEC and fmt.n_values == 6):
        degrees_options = (
            (fmt.degrees, not fmt.degrees)
            if rep is RotationRep.EULER
            else (
                False,
                True,
            )
        )
        for order, intrinsic, degrees in itertools.product(
            EULER_ORDERS, (True, False), degrees_options
        ):
            if (
                rep is RotationRep.EULER
                and order == fmt.euler_order
                and intrinsic == fmt.intrinsic
                and degrees == fmt.degrees
            ):
                continue
            name = _euler_name(order, intrinsic, degrees)
            alias = _PRESET_ALIASES.get((order, intrinsic, degrees))
            label = f"{name} ({alias})" if alias else name
            out[label] = PoseFormat.from_name(name)
        if rep is RotationRep.EULER:
            out["xyz-rotvec"] = PoseFormat.from_name("xyz-rotvec")
    elif rep in (RotationRep.QUAT_WXYZ, RotationRep.QUAT_XYZW):
        other = "xyz-quat-xyzw" if rep is RotationRep.QUAT_WXYZ else "xyz-quat-wxyz"
        out[other] = PoseFormat.from_name(other)
    elif rep is RotationRep.MATRIX:
        out["franka"] = PoseFormat.from_name("franka")
    elif rep is RotationRep.MATRIX_COLUMN_MAJOR:
        out["matrix"] = PoseFormat.from_name("matrix")
    return out


def alternative_readings(
    rows: Sequence[ArrayLike], fmt: PoseFormat, units: Units | str | None = None
) -> dict[str, list[Array]]:
    """The pose rows read in every :func:`alternative_formats` of ``fmt``, with the declared
    units (``T_base_flange`` lists, metres). Readings that do not parse are left out."""
    unit = fmt.units_or(units)
    out: dict[str, list[Array]] = {}
    for name, alt in alternative_formats(fmt).items():
        try:
            out[name] = poses_from_rows(rows, alt, unit)
        except InvalidPoseFormat:
            continue
    return out
