"""The frozen result of :func:`registry.core.handeye.solve.solve_hand_eye`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from registry.core.frames import FramedTransform
from registry.core.handeye.diagnostics import Code, Diagnostic, RotationDiversity, Severity
from registry.core.handeye.holdout import Holdout
from registry.core.handeye.model import Setup
from registry.core.handeye.residuals import MethodSpread, Residuals
from registry.core.handeye.variance import NoiseComponent
from registry.errors import CalibrationError

__all__ = [
    "HandEyeResult",
    "MethodResult",
    "RefinementSummary",
    "RejectedSample",
    "Selection",
]


@dataclass(frozen=True)
class MethodResult:
    """One solver's X (``transform``) and residuals, or its ``failure`` reason."""

    method: str
    transform: FramedTransform | None
    residuals: Residuals | None
    failure: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "transform": None if self.transform is None else self.transform.to_dict(),
            "residuals": None if self.residuals is None else self.residuals.to_dict(),
            "failure": self.failure,
        }


@dataclass(frozen=True)
class Selection:
    """Which result was selected (a method name or ``refined``) and why, with the numbers."""

    method: str
    reason: str


@dataclass(frozen=True)
class RejectedSample:
    """A view left out of the solve: its index in the caller's list and why."""

    index: int
    reason: str


@dataclass(frozen=True)
class RefinementSummary:
    """How the bundle adjustment went: start method, convergence, robot corrections, noise.

    ``rms_px``: reprojection RMS with the corrected robot poses; ``prior_rms``: corrections in
    units of the robot noise used (about 1 when it is right); ``max_correction_mm`` /
    ``_deg``: the largest robot pose correction. ``pixel_sigma_px``: the corner noise the
    pixels were weighted with (RMS over corners of the per-view values, estimated scale).
    ``noise``: the corner, robot rotation and robot translation noise, stated vs estimated from
    the data vs used (:mod:`.variance`), after ``noise_iterations``. ``x_sigma_mm`` /
    ``x_sigma_deg``: X's predicted 1-sigma translation and rotation along / about the axes of
    X's child frame (the camera frame eye-in-hand and eye-to-hand alike): the Gauss-Newton
    covariance of the bundle adjustment with the noise used (``x_sigma_data_*``) plus the
    intrinsics' share (``x_sigma_intrinsics_*``; ``intrinsics_covariance`` says in words where
    their covariance came from, ``intrinsics_source`` as a token: ``stored`` with the intrinsics,
    ``stated`` by the caller, or ``derived`` from the views); ``x_sigma_data_*`` is the bound
    without the intrinsics' share; ``x_covariance`` the whole (6, 6) covariance of X's right
    perturbation ``X @ exp(rotvec, t)`` (rad, m), both parts.
    """

    start: str
    success: bool
    message: str
    rms_px: float
    prior_rms: float
    max_correction_mm: float
    max_correction_deg: float
    pixel_sigma_px: float
    x_sigma_mm: tuple[float, float, float]
    x_sigma_deg: tuple[float, float, float]
    x_covariance: tuple[tuple[float, ...], ...]
    noise: tuple[NoiseComponent, ...]
    noise_iterations: int
    noise_converged: bool
    x_sigma_data_mm: tuple[float, float, float]
    x_sigma_data_deg: tuple[float, float, float]
    x_sigma_intrinsics_mm: tuple[float, float, float]
    x_sigma_intrinsics_deg: tuple[float, float, float]
    intrinsics_covariance: str
    intrinsics_source: str

    def noise_component(self, name: str) -> NoiseComponent:
        """``corners``, ``robot_rotation`` or ``robot_translation``."""
        return next(c for c in self.noise if c.name == name)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            k: (list(v) if isinstance(v, tuple) else v)
            for k, v in self.__dict__.items()
            if k not in ("noise", "x_covariance")
        }
        out["x_covariance"] = [list(row) for row in self.x_covariance]
        names = {"robot_translation": "robot_noise_mm", "robot_rotation": "robot_noise_deg"}
        for c in self.noise:
            out[names.get(c.name, "corner_noise_px")] = {
                k: v for k, v in c.to_dict().items() if k not in ("name", "unit")
            }
        return out


@dataclass(frozen=True)
class HandEyeResult:
    """Selected X with residuals, every method's result, rejected samples and diagnostics.

    ``transform`` is X (``T_flange_cam`` eye-in-hand, ``T_base_cam`` eye-to-hand); ``target``
    the fixed target pose (``T_base_target`` / ``T_flange_target``). ``method_spread``: distance
    of each valid method from the selected X (maxima over the core methods, without ANDREFF and
    LI, which are known to be 3-15x worse in translation). ``diversity``: rotation diversity of
    the views used (before outlier rejection). Error-level diagnostics mean
    the result must not be registered: check :attr:`ok` or call :meth:`raise_on_errors`.
    ``holdout``: leave-one-view-out figures of every candidate X (the refined one first, when
    there is one; empty without corner pixels).
    """

    setup: Setup
    transform: FramedTransform
    target: FramedTransform
    residuals: Residuals
    methods: tuple[MethodResult, ...]
    selected: Selection
    rejected_samples: tuple[RejectedSample, ...]
    diagnostics: tuple[Diagnostic, ...]
    refinement: RefinementSummary | None
    method_spread: MethodSpread
    diversity: RotationDiversity
    views_used: tuple[int, ...]
    holdout: tuple[Holdout, ...] = ()

    def holdout_of(self, name: str) -> Holdout | None:
        """Held-out figures of candidate ``name`` (a method or ``refined``)."""
        return next((h for h in self.holdout if h.name == name), None)

    @property
    def best_method_holdout(self) -> Holdout | None:
        """The closed-form method that predicts held-out views best."""
        methods = [h for h in self.holdout if h.name != "refined"]
        return min(methods, key=lambda h: h.rms_px) if methods else None

    @property
    def errors(self) -> tuple[Diagnostic, ...]:
        return tuple(d for d in self.diagnostics if d.severity is Severity.ERROR)

    @property
    def ok(self) -> bool:
        """False when any diagnostic is an error (the caller must refuse to register)."""
        return not self.errors

    def x_uncertainty(self) -> str | None:
        """X's predicted 1-sigma per camera axis as text (``"0.17, 0.16, 0.08 mm; ..."``), or
        ``None`` when the selected X is not the refined one (no covariance)."""
        ref = self.refinement
        if ref is None or self.selected.method != "refined":
            return None
        mm = ", ".join(f"{v:.3f}" for v in ref.x_sigma_mm)
        deg = ", ".join(f"{v:.4f}" for v in ref.x_sigma_deg)
        return f"{mm} mm; {deg} deg"

    def _holdout_dict(self) -> dict[str, Any] | None:
        if not self.holdout:
            return None
        sel, best = self.holdout_of(self.selected.method), self.best_method_holdout
        return {
            "selected": None if sel is None else {"name": sel.name, **sel.to_dict()},
            "best_method": None if best is None else {"name": best.name, **best.to_dict()},
            "candidates": [{"name": h.name, **h.to_dict()} for h in self.holdout],
        }

    def codes(self) -> set[Code]:
        return {d.code for d in self.diagnostics}

    def raise_on_errors(self) -> None:
        """Raise :class:`CalibrationError` naming every error-level diagnostic."""
        if self.errors:
            raise CalibrationError(
                "hand-eye result not trustworthy: "
                + "; ".join(f"[{d.code.value}] {d.message}" for d in self.errors)
            )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (the ``--json`` contract of issue 4)."""
        ref = self.refinement
        return {
            "setup": self.setup.value,
            "transform": self.transform.to_dict(),
            "target": self.target.to_dict(),
            "residuals": self.residuals.to_dict(),
            "methods": [m.to_dict() for m in self.methods],
            "method_spread": {
                "max_mm": self.method_spread.max_mm,
                "max_deg": self.method_spread.max_deg,
                "per_method": [
                    {"method": m, "mm": mm, "deg": deg}
                    for m, mm, deg in self.method_spread.per_method
                ],
            },
            "selected": {"method": self.selected.method, "reason": self.selected.reason},
            "rejected_samples": [
                {"index": r.index, "reason": r.reason} for r in self.rejected_samples
            ],
            "diagnostics": [d.to_dict() for d in self.diagnostics],
            "refinement": None if ref is None else ref.to_dict(),
            "holdout": self._holdout_dict(),
            "rotation_diversity": {
                "eigenvalues": list(self.diversity.eigenvalues),
                "ratio": self.diversity.ratio,
                "range_deg": self.diversity.range_deg,
            },
            "views_used": list(self.views_used),
        }
