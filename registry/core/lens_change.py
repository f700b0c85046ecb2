"""Whether the fiducial says the lens or intrinsics changed: then re-anchoring X is refused.

A re-anchor explains every change of the fiducial's pose by a camera move. That is wrong when
the lens changed, and two signs of it are measured against the commissioning reference:

- **reprojection**: the fiducial's RMS reprojection error under the registered ``K`` above
  :data:`REPROJECTION_FACTOR` times its commissioning level. The RMS over N frames x M corners
  has a relative noise of ~1/sqrt(2 N M) (a few per cent for a board), so 1.5x is far outside
  it; a distortion or focus change that warps or blurs the pattern raises it, a rigid camera
  move does not.
- **focal scale** (:mod:`registry.core.focal_scale`): the factor on ``fx, fy`` fitted with the
  pose moved from its commissioning value by more than :data:`FOCAL_SCALE_LIMIT` *and* by more
  than :data:`FOCAL_SIGMAS` sigma of the difference. 0.5 % is half of what a refocus or a lens
  swap gives (>= 1 %), and a focal error of 0.5 % already moves a point 0.6 m away by 3 mm
  along the axis, which a re-anchor would book as a camera move; the 3-sigma condition keeps a
  nudge from being refused (false refusals ~0.3 %) on a fiducial that resolves the scale
  poorly. When 3 sigma exceeds 1 % the fiducial cannot see a 1 % lens change at all, and the
  evidence says so (a note, not a refusal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from registry.core.focal_scale import FocalScale

__all__ = [
    "FOCAL_SCALE_LIMIT",
    "FOCAL_SIGMAS",
    "REPROJECTION_FACTOR",
    "LensEvidence",
    "lens_change_evidence",
]

REPROJECTION_FACTOR = 1.5
"""Reprojection RMS now over its commissioning level above which the lens changed."""
FOCAL_SCALE_LIMIT = 0.005
"""Focal-scale change (fraction) above which, when also significant, the lens changed."""
FOCAL_SIGMAS = 3.0
"""Significance (sigma of the difference) a focal-scale change needs to count."""


@dataclass(frozen=True)
class LensEvidence:
    """What was compared: reprojection RMS now and at commissioning (px; ``None``: not
    recorded), the focal-scale change (fraction) and its 1-sigma (``None``: not recorded), the
    problems found (each one refuses the re-anchor) and notes on what could not be checked."""

    rms_px: float
    reference_rms_px: float | None
    scale_change: float | None
    scale_change_sigma: float | None
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def changed(self) -> bool:
        """Whether the evidence says the lens or intrinsics changed."""
        return bool(self.problems)


def lens_change_evidence(
    rms_px: float,
    reference_rms_px: float | None,
    scale: FocalScale,
    reference_scale: float | None,
    reference_scale_sigma: float | None,
) -> LensEvidence:
    """Compare the fiducial now (``rms_px``, ``scale``) with its commissioning values."""
    problems: list[str] = []
    notes: list[str] = []
    if reference_rms_px is None or reference_rms_px <= 0.0:
        notes.append("the reference has no reprojection RMS on record: re-commission to compare")
    elif rms_px > REPROJECTION_FACTOR * reference_rms_px:
        problems.append(
            f"reprojection under the registered intrinsics is {rms_px:.3f} px, "
            f"{rms_px / reference_rms_px:.1f}x its commissioning level {reference_rms_px:.3f} px "
            f"(limit {REPROJECTION_FACTOR:g}x): the lens or its distortion changed"
        )
    change = sigma = None
    if reference_scale is None or reference_scale_sigma is None:
        notes.append("the reference has no focal scale on record: re-commission to compare")
    else:
        change = scale.scale - reference_scale
        sigma = math.hypot(scale.sigma, reference_scale_sigma)
        limit = max(FOCAL_SCALE_LIMIT, FOCAL_SIGMAS * sigma)
        if abs(change) > limit:
            problems.append(
                f"the fiducial's apparent size says the focal length changed by "
                f"{100.0 * change:+.2f} % (sigma {100.0 * sigma:.2f} %, limit "
                f"{100.0 * limit:.2f} %): refocused or another lens? recalibrate the intrinsics"
            )
        if FOCAL_SIGMAS * sigma > 0.01:
            notes.append(
                f"this fiducial resolves the focal scale to {100.0 * FOCAL_SIGMAS * sigma:.1f} % "
                "(3 sigma): a 1 % lens change would go unseen (a larger board or camera "
                "resolves it)"
            )
    return LensEvidence(rms_px, reference_rms_px, change, sigma, problems, notes)
