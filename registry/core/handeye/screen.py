"""Screening of the data before any solver runs: weak views, inverted poses, conventions, units.

These checks judge the inputs through X-free invariants (see :mod:`motion`) and the corner
pixels, so that a wrong reading of the data is named instead of solved.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from registry.core.handeye.diagnostics import (
    Code,
    Diagnostic,
    Reading,
    RotationDiversity,
    Severity,
    check_convention,
    check_rotation_diversity,
    check_units,
)
from registry.core.handeye.model import Camera, Setup, ViewObservation
from registry.core.handeye.projection import pack_corners
from registry.core.handeye.residuals import batch_inv, reprojection_errors
from registry.core.handeye.result import RejectedSample

__all__ = ["screen_data", "target_inverted_by_pixels", "weak_views"]

Array = NDArray[np.float64]


def weak_views(
    observations: Sequence[ViewObservation | None], min_corners: int
) -> tuple[list[int], list[RejectedSample], list[Diagnostic]]:
    """``(used view indices, rejected, weak-view diagnostics)``: views without a detection or
    with fewer than ``min_corners`` corners are rejected."""
    used, rejected, diags = [], [], []
    # A target with fewer corners than min_corners (a single marker has 4) is judged against
    # the most corners any view saw, not against an impossible count.
    counts = [o.n_corners for o in observations if o is not None and o.n_corners is not None]
    min_corners = min(min_corners, max(counts, default=min_corners))
    for i, obs in enumerate(observations):
        n = None if obs is None else obs.n_corners
        if obs is None:
            reason = "target not detected"
        elif n is not None and n < min_corners:
            reason = f"only {n} corners (< {min_corners})"
        else:
            used.append(i)
            continue
        rejected.append(RejectedSample(i, f"weak view: {reason}"))
        diags.append(Diagnostic(Code.WEAK_VIEW, Severity.WARNING, f"view {i}: {reason}; excluded"))
    return used, rejected, diags


def target_inverted_by_pixels(
    B: Array, observations: Sequence[ViewObservation], camera: Camera | None
) -> bool | None:
    """Do the corner pixels say the target poses are inverted? ``None`` without pixels."""
    with_px = [i for i, o in enumerate(observations) if o.uv is not None]
    if camera is None or not with_px:
        return None
    corners = pack_corners([observations[i] for i in with_px])
    B_px = B[with_px]
    given = float(np.median(reprojection_errors(camera, B_px, corners)))
    inverted = float(np.median(reprojection_errors(camera, batch_inv(B_px), corners)))
    return bool(inverted < given)


def screen_data(
    A: Array,
    B: Array,
    alternatives: Mapping[str, Array],
    setup: Setup,
    target_inverted: bool | None,
    diversity: RotationDiversity,
) -> tuple[list[Diagnostic], bool]:
    """Diagnostics about the data itself; ``structural`` is True when rotations are unusable."""
    diags = check_rotation_diversity(diversity)
    degenerate = any(d.severity is Severity.ERROR for d in diags)
    inv = Code.TRANSFORM_INVERTED
    if target_inverted:
        diags.append(
            Diagnostic(
                inv,
                Severity.ERROR,
                "target poses are inverted: the board corners reproject through T_cam_target^-1, "
                "not T_cam_target (T_target_cam given as T_cam_target)",
            )
        )
        return diags, True
    other = "eye-in-hand" if setup is Setup.EYE_TO_HAND else "eye-to-hand"
    readings = [
        Reading(
            f"robot poses look inverted (T_flange_base given as T_base_flange, or the setup is "
            f"{other})",
            inv,
            batch_inv(A),
            B,
        )
    ]
    if target_inverted is None:
        readings.append(
            Reading(
                "target poses look inverted (T_target_cam given as T_cam_target)",
                inv,
                A,
                batch_inv(B),
            )
        )
    readings += [
        Reading(
            f"robot poses fit when read as {name!r}", Code.ROTATION_CONVENTION_MISMATCH, A_alt, B
        )
        for name, A_alt in alternatives.items()
    ]
    conv = check_convention(A, B, readings, compare_scores=not degenerate)
    structural = bool(conv)
    diags += conv
    diags += check_units(A, B, rotation_ok=not structural and not degenerate)
    return diags, structural
