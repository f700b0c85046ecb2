"""Diagnostics that name the classic hand-eye failures instead of returning a confident wrong X.

Each check looks at the data through X-free invariants of ``M_ij X = X N_ij`` (see
:mod:`motion`) or at the solved methods, and returns :class:`Diagnostic` records. Severity
``error`` means the data cannot give a trustworthy X: the caller must refuse to register.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from registry.core.handeye.methods import MethodSolution, check_solution
from registry.core.handeye.motion import relative_motions, rotation_residuals_deg, rotvecs
from registry.core.handeye.opencv_adapter import Method, solve_ax_xb
from registry.core.handeye.residuals import MethodSpread, compute_residuals, method_spread

__all__ = [
    "Code",
    "Diagnostic",
    "Reading",
    "RotationDiversity",
    "Severity",
    "check_convention",
    "check_methods_agree",
    "check_rotation_diversity",
    "check_units",
    "core_method_spread",
    "rotation_diversity",
]

Array = NDArray[np.float64]


class Severity(enum.Enum):
    INFO = "info"
    WARNING = "warning"
    ERROR = "error"


class Code(enum.Enum):
    """Stable diagnostic codes (they appear in ``--json`` output and tests)."""

    ROTATION_DIVERSITY_LOW = "rotation-diversity-low"
    UNITS_MISMATCH = "units-mismatch"
    ROTATION_CONVENTION_MISMATCH = "rotation-convention-mismatch"
    TRANSFORM_INVERTED = "transform-inverted"
    SAMPLE_OUTLIER = "sample-outlier"
    WEAK_VIEW = "weak-view"
    METHODS_DISAGREE = "methods-disagree"
    REFINEMENT_FAILED = "refinement-failed"
    ROBOT_NOISE_UNDERSTATED = "robot-noise-understated"
    NOISE_NOT_SEPARABLE = "noise-not-separable"
    HOLDOUT_WORSE = "holdout-worse"


@dataclass(frozen=True)
class Diagnostic:
    """One finding: a stable ``code``, its ``severity`` and a one-line human ``message``."""

    code: Code
    severity: Severity
    message: str

    def to_dict(self) -> dict[str, str]:
        return {"code": self.code.value, "severity": self.severity.value, "message": self.message}


# Thresholds. Diversity: the scatter of relative-rotation axes (weighted by angle squared) needs
# a second eigenvalue, or the translation along the one axis is unobservable.
DIVERSITY_ERROR_RATIO = 0.005
DIVERSITY_WARN_RATIO = 0.05
RANGE_ERROR_DEG = 5.0
RANGE_WARN_DEG = 20.0
# Rotational AX=XB residual (median over pairs): real PnP gives ~1 deg, a wrong convention or an
# inverted pose tens of degrees.
ROTATION_RESIDUAL_LIMIT_DEG = 3.0
SCORE_FACTOR = 5.0
SCORE_FLOOR_MM = 1.0
TIE_FACTOR = 2.0
# Translation scale between robot and camera (robot / camera): outside [1/2, 2] is a units error.
SCALE_LIMIT = 2.0
SCALE_LIMIT_ROUGH = 8.0
KNOWN_FACTORS = {
    1000.0: "robot translations look like millimetres read as metres",
    0.001: "robot translations look like metres read as millimetres (or board size in mm)",
    25.4: "robot translations look like millimetres read as inches",
    1 / 25.4: "robot translations look like inches read as millimetres",
    10.0: "robot translations look like millimetres read as centimetres",
    0.1: "robot translations look like centimetres read as millimetres",
    100.0: "robot translations look like centimetres read as metres",
    0.01: "robot translations look like metres read as centimetres",
}
# Method disagreement, over the methods known to be accurate (ANDREFF and LI are 3-15x worse in
# translation and would always "disagree").
CORE_METHODS_EXCLUDE = frozenset({"andreff", "li"})
DISAGREE_MIN_MM = 2.0
DISAGREE_MIN_DEG = 0.2
DISAGREE_FACTOR = 3.0


@dataclass(frozen=True)
class RotationDiversity:
    """How well the robot rotations pin X down.

    ``eigenvalues``: of the scatter of relative-rotation axes of the robot side, each axis
    weighted by its angle squared (noise on near-zero rotations does not count), descending,
    normalised to sum 1. ``ratio`` = second / first eigenvalue: 0 when all rotations share one
    axis (the translation along it is then unobservable). ``range_deg``: the largest relative
    rotation between any two views.
    """

    eigenvalues: tuple[float, float, float]
    ratio: float
    range_deg: float


def rotation_diversity(A: Array) -> RotationDiversity:
    """:class:`RotationDiversity` of the robot side ``A`` (N, 4, 4)."""
    M, _ = relative_motions(A, A)
    rv = rotvecs(M)
    S = rv.T @ rv
    total = float(np.trace(S))
    ev = np.sort(np.linalg.eigvalsh(S))[::-1] / total if total > 0 else np.zeros(3)
    ratio = float(ev[1] / ev[0]) if ev[0] > 0 else 0.0
    range_deg = float(np.degrees(np.linalg.norm(rv, axis=1).max(initial=0.0)))
    return RotationDiversity((float(ev[0]), float(ev[1]), float(ev[2])), ratio, range_deg)


def check_rotation_diversity(diversity: RotationDiversity) -> list[Diagnostic]:
    """``rotation-diversity-low``: error when degenerate (one axis, or almost no rotation)."""
    ev, ratio, range_deg = diversity.eigenvalues, diversity.ratio, diversity.range_deg
    detail = (
        f"rotation range {range_deg:.1f} deg, axis-scatter eigenvalues "
        f"{ev[0]:.3f}/{ev[1]:.3f}/{ev[2]:.3f}"
    )
    if range_deg < RANGE_ERROR_DEG:
        return [
            Diagnostic(
                Code.ROTATION_DIVERSITY_LOW,
                Severity.ERROR,
                f"robot barely rotates between views ({detail}): X is not observable; rotate the "
                f"tool by >= {RANGE_WARN_DEG:.0f} deg about at least two different axes",
            )
        ]
    if ratio < DIVERSITY_ERROR_RATIO:
        return [
            Diagnostic(
                Code.ROTATION_DIVERSITY_LOW,
                Severity.ERROR,
                f"all rotations are about one axis ({detail}): the translation along that axis "
                "is unobservable; add views rotated about a second axis",
            )
        ]
    if ratio < DIVERSITY_WARN_RATIO or range_deg < RANGE_WARN_DEG:
        return [
            Diagnostic(
                Code.ROTATION_DIVERSITY_LOW,
                Severity.WARNING,
                f"little rotation diversity ({detail}): X will be poorly conditioned; "
                f"aim for >= {RANGE_WARN_DEG:.0f} deg about several axes",
            )
        ]
    return []


def median_rotation_residual_deg(A: Array, B: Array) -> float:
    """Median rotational AX=XB residual (deg) over all pairs of views."""
    return float(np.median(rotation_residuals_deg(A, B)[1]))


@dataclass(frozen=True, eq=False)
class Reading:
    """One interpretation of the raw data: robot side ``A`` and camera side ``B`` (N, 4, 4).

    ``code`` is the diagnostic raised when this reading fits and the declared one does not.
    """

    name: str
    code: Code
    A: Array
    B: Array


def reading_fit(A: Array, B: Array) -> tuple[float, float]:
    """``(median rotational residual deg, consistency score mm)`` of a reading (PARK's X)."""
    rot = median_rotation_residual_deg(A, B)
    try:
        X, _ = check_solution(solve_ax_xb(A, B, Method.PARK))
    except cv2.error:
        X = None
    if X is None:
        return rot, float("inf")
    return rot, compute_residuals(A, B, X)[1].score_mm


def _mm(score: float) -> str:
    return f"{score:.1f} mm" if np.isfinite(score) else "no valid X"


def check_convention(
    A: Array, B: Array, readings: Sequence[Reading] = (), *, compare_scores: bool = True
) -> list[Diagnostic]:
    """``transform-inverted`` / ``rotation-convention-mismatch``: does another reading fit?

    The declared data is suspect when its rotational AX=XB residual (X-free up to R_X) exceeds
    ``ROTATION_RESIDUAL_LIMIT_DEG``, or when another reading is rotationally fine and more than
    ``SCORE_FACTOR`` times more consistent in translation. Rotation alone cannot tell an inverted
    pose from some Euler-order mix-ups (a swapped order is a conjugated inverse), so the readings
    that pass the rotation test are ranked by translation consistency.
    """
    limit = ROTATION_RESIDUAL_LIMIT_DEG
    rot, score = reading_fit(A, B)
    fits = []
    for reading in readings:
        r_rot, r_score = reading_fit(reading.A, reading.B)
        if r_rot <= limit:
            fits.append((r_score, r_rot, reading))
    fits.sort(key=lambda f: (f[0], f[1]))
    bad = rot > limit
    better = compare_scores and bool(fits) and score > SCORE_FACTOR * fits[0][0] + SCORE_FLOOR_MM
    if fits and (bad or better):
        r_score, r_rot, reading = fits[0]
        tied = [
            f[2]
            for f in fits[1:]
            if f[2].code is reading.code and f[0] <= TIE_FACTOR * r_score + SCORE_FLOOR_MM
        ]
        name = " or ".join([reading.name, *(t.name for t in tied)])
        return [
            Diagnostic(
                reading.code,
                Severity.ERROR,
                f"{name}: as declared the rotational AX=XB residual is {rot:.1f} deg and the "
                f"consistency {_mm(score)}; read that way {r_rot:.2f} deg and {_mm(r_score)}",
            )
        ]
    if not bad:
        return []
    n_alt = sum(1 for r in readings if r.code is Code.ROTATION_CONVENTION_MISMATCH)
    tried = f"; none of {n_alt} alternative readings fits either" if n_alt else ""
    # Just above the limit with nothing that fits better may be noisy poses, not a convention.
    severity = Severity.ERROR if rot > 2.0 * limit else Severity.WARNING
    return [
        Diagnostic(
            Code.ROTATION_CONVENTION_MISMATCH,
            severity,
            f"robot rotations do not match the camera: rotational AX=XB residual {rot:.1f} deg "
            f"(expected < {limit:.0f}){tried}; check the Euler order, intrinsic/extrinsic, "
            "degrees/radians and the quaternion order of the pose format",
        )
    ]


def translation_scale(A: Array, B: Array, R_X: Array | None) -> float:
    """Robot-to-camera translation scale ``k`` (robot translations = k x true): 1 when consistent.

    With ``R_X`` known, least squares on ``(R_M - I) t_X + t_M / k = R_X t_N`` over all pairs;
    without it (no rotation to fit R_X), the ratio of median relative translation lengths.
    """
    M, N = relative_motions(A, B)
    if R_X is None:
        tm = np.median(np.linalg.norm(M[:, :3, 3], axis=1))
        tn = np.median(np.linalg.norm(N[:, :3, 3], axis=1))
        return float(tm / tn) if tn > 0 else float("nan")
    P = len(M)
    lhs = np.zeros((P, 3, 4))
    lhs[:, :, :3] = M[:, :3, :3] - np.eye(3)
    lhs[:, :, 3] = M[:, :3, 3]
    rhs = N[:, :3, 3] @ R_X.T
    keep = np.ones(P, dtype=bool)
    sol: Array = np.zeros(4)
    for _ in range(3):
        # Trimmed least squares: a stale pose spoils N-1 pairs and must not set the scale.
        fit = np.linalg.lstsq(lhs[keep].reshape(-1, 4), rhs[keep].reshape(-1), rcond=None)
        sol = np.asarray(fit[0], dtype=np.float64)
        r = np.linalg.norm(np.einsum("pij,j->pi", lhs, sol) - rhs, axis=1)
        keep = r <= 3.0 * np.median(r) + 1e-12
    return float(1.0 / sol[3]) if sol[3] != 0 else float("inf")


def check_units(A: Array, B: Array, rotation_ok: bool) -> list[Diagnostic]:
    """``units-mismatch`` naming the factor between robot and camera translations."""
    R_X = rotation_residuals_deg(A, B)[0] if rotation_ok else None
    k = translation_scale(A, B, R_X)
    if not np.isfinite(k) or k <= 0:
        return []
    # Without a usable rotation the ratio of motion lengths is only good to a factor of a few.
    limit = SCALE_LIMIT if R_X is not None else SCALE_LIMIT_ROUGH
    if 1.0 / limit <= k <= limit:
        return []
    factor, why = min(KNOWN_FACTORS.items(), key=lambda kv: abs(np.log(kv[0] / k)))
    if abs(np.log(factor / k)) > np.log(1.3):
        factor_text = f"{k:.4g}"
        why = "check the units of the robot poses and of the board"
    else:
        factor_text = f"{factor:g}"
    return [
        Diagnostic(
            Code.UNITS_MISMATCH,
            Severity.ERROR,
            f"robot translations are {factor_text}x what the camera sees (measured {k:.4g}): "
            f"{why}; declare the right units",
        )
    ]


def core_method_spread(solutions: Sequence[MethodSolution], X_ref: Array) -> MethodSpread:
    """Spread of the valid methods about ``X_ref``, over the core methods (without ANDREFF and
    LI, unless nothing else is valid)."""
    named = [(s.method.value, s.X) for s in solutions if s.X is not None]
    return method_spread(named, X_ref, CORE_METHODS_EXCLUDE)


def check_methods_agree(
    solutions: Sequence[MethodSolution], X_ref: Array, consistency_mm: float, consistency_deg: float
) -> list[Diagnostic]:
    """``methods-disagree`` when the valid core methods spread beyond what the data noise explains.

    The limit is ``max(2 mm, 3 x mean consistency)`` and ``max(0.2 deg, 3 x mean consistency)``.
    """
    spread = core_method_spread(solutions, X_ref)
    max_mm, max_deg = spread.max_mm, spread.max_deg
    lim_mm = max(DISAGREE_MIN_MM, DISAGREE_FACTOR * consistency_mm)
    lim_deg = max(DISAGREE_MIN_DEG, DISAGREE_FACTOR * consistency_deg)
    if max_mm <= lim_mm and max_deg <= lim_deg:
        return []
    core = [r for r in spread.per_method if r[0] not in CORE_METHODS_EXCLUDE] or spread.per_method
    worst = max(core, key=lambda r: max(r[1] / lim_mm, r[2] / lim_deg))
    return [
        Diagnostic(
            Code.METHODS_DISAGREE,
            Severity.WARNING,
            f"solver methods disagree by up to {max_mm:.1f} mm / {max_deg:.2f} deg (limit "
            f"{lim_mm:.1f} mm / {lim_deg:.2f} deg; worst {worst[0]}): the data does not pin X down",
        )
    ]
