"""Plausibility bounds of a robot cell's geometry, checked where poses and transforms enter.

A finite number is not yet a sensible one: ``-1e308`` mm passes every finiteness check and
registers as a hand-eye transform whose difference to the last one overflows to infinity. No
transform between a cell's frames (base, flange, camera, fiducial, object, grasp) is anywhere
near :data:`MAX_TRANSLATION_M` long; a longer one is a unit or typing mistake.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["MAX_ROBOT_POSE_M", "MAX_TRANSLATION_M", "translation_problem"]

MAX_TRANSLATION_M = 100.0
"""Longest translation accepted in a stored transform (and a pose registered as one), metres."""

MAX_ROBOT_POSE_M = 1.0e6
"""Longest translation accepted in a robot pose read for solving, metres. Looser on purpose: a
pose file in mm declared as metres (a few km) must reach the hand-eye solver, whose units
diagnostic names the factor 1000; no unit mistake explains 1000 km, and numbers that large
overflow the solver."""


def translation_problem(
    t_m: ArrayLike, units: str = "m", limit_m: float = MAX_TRANSLATION_M
) -> str | None:
    """Why translation ``t_m`` (3,), metres, is implausible (``None`` when it is not).

    ``units`` is the unit the value was written in (``m`` or ``mm``): the message quotes the
    value as the user wrote it, and in metres. ``limit_m``: the longest plausible, metres.
    """
    t = np.asarray(t_m, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(t)):
        return "translation is not finite (NaN or infinity)"
    # |t| scaled by its largest component: the plain norm of (-1e308, ...) overflows.
    biggest = float(np.max(np.abs(t))) if t.size else 0.0
    norm_m = biggest * float(np.linalg.norm(t / biggest)) if biggest > 0.0 else 0.0
    if norm_m <= limit_m:
        return None
    written = f"{norm_m * 1000.0:.6g} mm = {norm_m:.6g} m" if units == "mm" else f"{norm_m:.6g} m"
    return (
        f"translation length {written} is over the {limit_m:g} m allowed here: no robot "
        "cell is that large (a unit mistake? translations are metres, or mm where the "
        "format or --units says so)"
    )
