"""Plausibility bounds of a robot cell's geometry, checked where poses and transforms enter.

A finite number is not yet a sensible one: ``-1e308`` mm passes every finiteness check and
registers as a hand-eye transform whose difference to the last one overflows to infinity. No
transform between a cell's frames (base, flange, camera, fiducial, object, grasp) is anywhere
near :data:`MAX_TRANSLATION_M` long; a longer one is a unit or typing mistake.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["MAX_TRANSLATION_M", "translation_problem"]

MAX_TRANSLATION_M = 100.0
"""Longest translation accepted in a pose or a stored transform, metres."""


def translation_problem(t_m: ArrayLike, units: str = "m") -> str | None:
    """Why translation ``t_m`` (3,), metres, is implausible (``None`` when it is not).

    ``units`` is the unit the value was written in (``m`` or ``mm``): the message quotes the
    value as the user wrote it, and in metres.
    """
    t = np.asarray(t_m, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(t)):
        return "translation is not finite (NaN or infinity)"
    # |t| scaled by its largest component: the plain norm of (-1e308, ...) overflows.
    biggest = float(np.max(np.abs(t))) if t.size else 0.0
    norm_m = biggest * float(np.linalg.norm(t / biggest)) if biggest > 0.0 else 0.0
    if norm_m <= MAX_TRANSLATION_M:
        return None
    written = f"{norm_m * 1000.0:.6g} mm = {norm_m:.6g} m" if units == "mm" else f"{norm_m:.6g} m"
    return (
        f"translation length {written} is over the {MAX_TRANSLATION_M:g} m any robot cell "
        "spans (a unit mistake? translations are metres, or mm where --units mm says so)"
    )
