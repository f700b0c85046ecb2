"""Choose X by evidence the solve did not see: leave-one-view-out prediction.

The candidates are the refined X and every valid closed-form method. Each is scored by its
held-out reprojection RMS (:mod:`.holdout`); the lowest wins, except that the refined X is kept
when the best method's advantage is within the noise of the comparison (a paired t statistic
over the views below :data:`SIGNIFICANT_T`, or less than :data:`MATERIAL`): the refinement
models the robot's noise, the closed forms do not, and a difference the held-out views cannot
resolve is no evidence against it. The reason says which, with the numbers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from registry.core.handeye.holdout import Holdout

__all__ = ["MATERIAL", "SIGNIFICANT_T", "Choice", "choose", "significantly_better"]

SIGNIFICANT_T = 2.0
"""Paired t statistic (per-view mean squared held-out error) above which a method's better
prediction counts as evidence against the refined X."""
MATERIAL = 0.05
"""...and it must be better by at least this fraction of the held-out RMS: the held-out error is
mostly the held-out view's own robot and corner noise, and an X fitted to the measured poses
(as the closed forms are) wins by a few per cent on it without being closer to the truth."""


@dataclass(frozen=True)
class Choice:
    """The chosen candidate's ``name``, the best closed-form method's, why, and whether the
    refined X was kept although a method predicted the held-out views better (``kept_worse``)."""

    name: str
    best_method: str
    reason: str
    kept_worse: bool


def paired_t(a: Holdout, b: Holdout) -> float:
    """t statistic of ``a``'s per-view squared error minus ``b``'s (> 0: ``a`` predicts worse)."""
    d = np.array(a.per_view_sq_px) - np.array(b.per_view_sq_px)
    d = d[np.isfinite(d)]
    if len(d) < 2:
        return float("inf") if float(np.sum(d)) > 0 else 0.0
    sd = float(np.std(d, ddof=1))
    if sd == 0.0:
        return 0.0
    return float(np.mean(d) / (sd / np.sqrt(len(d))))


def significantly_better(a: Holdout, b: Holdout, material: float = MATERIAL) -> bool:
    """True when ``a`` predicts held-out views better than ``b`` by at least ``material`` (a
    fraction of the RMS) and beyond the noise of the comparison (paired t over the views at
    least :data:`SIGNIFICANT_T`)."""
    return a.rms_px < (1.0 - material) * b.rms_px and paired_t(b, a) >= SIGNIFICANT_T


def _fmt(h: Holdout) -> str:
    return f"{h.rms_px:.3f} px, {h.consistency_mm:.2f} mm / {h.consistency_deg:.3f} deg"


def choose(refined: Holdout | None, methods: Sequence[Holdout]) -> Choice:
    """Pick between ``refined`` (None: the refinement failed) and ``methods`` (non-empty)."""
    best = min(methods, key=lambda h: h.rms_px)
    n = len(best.per_view_sq_px)
    head = f"leave-one-view-out over {n} views"
    if refined is None or not np.isfinite(refined.rms_px):
        return Choice(
            best.name, best.name, f"{head}: {best.name} predicts best ({_fmt(best)})", False
        )
    if refined.rms_px <= best.rms_px:
        return Choice(
            "refined",
            best.name,
            f"{head}: refined predicts best ({_fmt(refined)}; best method {best.name} "
            f"{_fmt(best)})",
            False,
        )
    t = paired_t(refined, best)
    worse = 100.0 * (refined.rms_px / best.rms_px - 1.0)
    if not significantly_better(best, refined):
        return Choice(
            "refined",
            best.name,
            f"{head}: refined ({_fmt(refined)}) predicts {worse:.1f} % worse than {best.name} "
            f"({_fmt(best)}), within the noise of the comparison (paired t = {t:.1f}; a method "
            f"replaces it at t >= {SIGNIFICANT_T:g} and >= {100 * MATERIAL:.0f} % better); kept "
            "because it models the robot's noise",
            True,
        )
    return Choice(
        best.name,
        best.name,
        f"{head}: {best.name} predicts best ({_fmt(best)}); refined {_fmt(refined)} is "
        f"{worse:.1f} % worse (paired t = {t:.1f})",
        False,
    )
