"""Diagnostics that name the classic hand-eye failures instead of returning a confident wrong X.

Each check looks at the data through X-free invariants of ``M_ij X = X N_ij`` (see
:mod:`motion`) or at the solved methods, and returns :class:`Diagnostic` records. Severity
``error`` means the data cannot give a trustworthy X: the caller must refuse to register.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from registry.core.handeye.methods import MethodSolution
from registry.core.handeye.motion import relative_motions, rotation_residuals_deg, rotvecs

__all__ = [
    "Code",
    "Diagnostic",
    "Severity",
    "check_convention",
    "check_methods_agree",
    "check_rotation_diversity",
    "check_units",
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
# Translation scale between robot and camera (robot / camera): outside [1/2, 2] is a units error.
SCALE_LIMIT = 2.0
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


def rotation_diversity(A: Array) -> tuple[Array, float]:
    """``(eigenvalues (3,) descending, normalised to sum 1; rotation range in degrees)``.

    Eigenvalues of the scatter of relative-rotation axes of the robot side, each axis weighted by
    its angle squared (so noise on near-zero rotations does not count); the range is the largest
    relative rotation between any two views.
    """
    M, _ = relative_motions(A, A)
    rv = rotvecs(M)
    S = rv.T @ rv
    total = float(np.trace(S))
    ev = np.sort(np.linalg.eigvalsh(S))[::-1] / total if total > 0 else np.zeros(3)
    return ev, float(np.degrees(np.linalg.norm(rv, axis=1).max(initial=0.0)))


def check_rotation_diversity(A: Array) -> list[Diagnostic]:
    """``rotation-diversity-low``: error when degenerate (one axis, or almost no rotation)."""
    ev, range_deg = rotation_diversity(A)
    ratio = float(ev[1] / ev[0]) if ev[0] > 0 else 0.0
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


def check_convention(
    A: Array,
    B: Array,
    alternatives: Mapping[str, Array] | None = None,
    inverted: Mapping[str, tuple[Array, Array]] | None = None,
) -> list[Diagnostic]:
    """``transform-inverted`` / ``rotation-convention-mismatch`` from the rotational residual.

    ``inverted``: name -> ``(A, B)`` with robot and/or target poses inverted; ``alternatives``:
    name -> ``A`` (N, 4, 4) built from another reading of the raw robot poses. When the declared
    data is inconsistent and one of these fits, it is named.
    """
    given = median_rotation_residual_deg(A, B)
    if given <= ROTATION_RESIDUAL_LIMIT_DEG:
        return []
    limit = ROTATION_RESIDUAL_LIMIT_DEG
    for name, (A_alt, B_alt) in (inverted or {}).items():
        r = median_rotation_residual_deg(A_alt, B_alt)
        if r <= limit and r < given / 3.0:
            return [
                Diagnostic(
                    Code.TRANSFORM_INVERTED,
                    Severity.ERROR,
                    f"{name}: rotational AX=XB residual {given:.1f} deg as given, {r:.2f} deg "
                    "with the inverse; fix the pose direction (T_a_b vs T_b_a) or the setup",
                )
            ]
    fits = sorted(
        ((median_rotation_residual_deg(A_alt, B), name) for name, A_alt in (alternatives or {}).items()),
    )
    if fits and fits[0][0] <= limit and fits[0][0] < given / 3.0:
        r, name = fits[0]
        return [
            Diagnostic(
                Code.ROTATION_CONVENTION_MISMATCH,
                Severity.ERROR,
                f"robot rotations do not match the camera (rotational AX=XB residual {given:.1f} "
                f"deg) but read as {name!r} they do ({r:.2f} deg): the pose format is {name!r}",
            )
        ]
    tried = f"; none of {len(fits)} alternative readings fits either" if fits else ""
    return [
        Diagnostic(
            Code.ROTATION_CONVENTION_MISMATCH,
            Severity.ERROR,
            f"robot rotations do not match the camera: rotational AX=XB residual {given:.1f} deg "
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
    lhs = np.zeros((3 * P, 4))
    lhs[:, :3] = (M[:, :3, :3] - np.eye(3)).reshape(3 * P, 3)
    lhs[:, 3] = M[:, :3, 3].reshape(3 * P)
    rhs = (N[:, :3, 3] @ R_X.T).reshape(3 * P)
    sol, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    return float(1.0 / sol[3]) if sol[3] != 0 else float("inf")


def check_units(A: Array, B: Array, rotation_ok: bool) -> list[Diagnostic]:
    """``units-mismatch`` naming the factor between robot and camera translations."""
    R_X = rotation_residuals_deg(A, B)[0] if rotation_ok else None
    k = translation_scale(A, B, R_X)
    if not np.isfinite(k) or k <= 0:
        return []
    if 1.0 / SCALE_LIMIT <= k <= SCALE_LIMIT:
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


def method_spread(
    solutions: Sequence[MethodSolution], X_ref: Array
) -> tuple[float, float, list[tuple[str, float, float]]]:
    """``(max mm, max deg, [(method, mm, deg)])``: distance of each valid method from ``X_ref``
    (max over the core methods, i.e. without ANDREFF and LI)."""
    rows = []
    for s in solutions:
        if s.X is None:
            continue
        d_mm = 1000.0 * float(np.linalg.norm(s.X[:3, 3] - X_ref[:3, 3]))
        D = s.X[:3, :3].T @ X_ref[:3, :3]
        d_deg = float(np.degrees(np.arccos(np.clip((np.trace(D) - 1.0) / 2.0, -1.0, 1.0))))
        rows.append((s.method.value, d_mm, d_deg))
    core = [r for r in rows if r[0] not in CORE_METHODS_EXCLUDE] or rows
    return (
        max((r[1] for r in core), default=0.0),
        max((r[2] for r in core), default=0.0),
        rows,
    )


def check_methods_agree(
    solutions: Sequence[MethodSolution], X_ref: Array, consistency_mm: float, consistency_deg: float
) -> list[Diagnostic]:
    """``methods-disagree`` when the valid core methods spread beyond what the data noise explains.

    The limit is ``max(2 mm, 3 x mean consistency)`` and ``max(0.2 deg, 3 x mean consistency)``.
    """
    max_mm, max_deg, rows = method_spread(solutions, X_ref)
    lim_mm = max(DISAGREE_MIN_MM, DISAGREE_FACTOR * consistency_mm)
    lim_deg = max(DISAGREE_MIN_DEG, DISAGREE_FACTOR * consistency_deg)
    if max_mm <= lim_mm and max_deg <= lim_deg:
        return []
    worst = max(
        (r for r in rows if r[0] not in CORE_METHODS_EXCLUDE), key=lambda r: r[1] / lim_mm
    )
    return [
        Diagnostic(
            Code.METHODS_DISAGREE,
            Severity.WARNING,
            f"solver methods disagree by up to {max_mm:.1f} mm / {max_deg:.2f} deg (limit "
            f"{lim_mm:.1f} mm / {lim_deg:.2f} deg; worst {worst[0]}): the data does not pin X down",
        )
    ]
