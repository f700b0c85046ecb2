"""A report's verdict line: the registry's acceptance-gate outcome, in the field's words.

The word comes from :mod:`registry.gates` with the thresholds the registry is configured with,
so a report never says something the registry would not: hand-eye fixed-target consistency
< 1 mm ``good``, 1-3 mm ``usable``, > 3 mm (or > 1.5 deg) ``suspect``; intrinsics RMS < 0.3 px
``good``, up to 0.5 px ``acceptable``, above ``poor`` (defaults).
"""

from __future__ import annotations

from dataclasses import dataclass

from registry.gates import GateReport, GateThresholds, Grade, grade_hand_eye, grade_intrinsics

__all__ = ["Verdict", "hand_eye_verdict", "intrinsics_verdict"]

_CSS = {Grade.GOOD: "verdict-good", Grade.ACCEPTABLE: "verdict-acceptable"}
HAND_EYE_WORDS = {Grade.GOOD: "good", Grade.ACCEPTABLE: "usable", Grade.REJECTED: "suspect"}
INTRINSICS_WORDS = {Grade.GOOD: "good", Grade.ACCEPTABLE: "acceptable", Grade.REJECTED: "poor"}


@dataclass(frozen=True)
class Verdict:
    """``word`` (the verdict), ``css`` (its report style) and ``detail`` (the numbers behind)."""

    word: str
    css: str
    detail: str

    @property
    def text(self) -> str:
        return f"Verdict: {self.word} — {self.detail}"


def _gate_detail(gate: GateReport) -> str:
    if gate.failures:
        return "rejected by the acceptance gate: " + "; ".join(gate.failures)
    return f"acceptance gate: {gate.grade.value}"


def hand_eye_verdict(
    consistency_mean_mm: float,
    consistency_mean_deg: float,
    limits: GateThresholds,
    *,
    error_codes: tuple[str, ...] = (),
) -> Verdict:
    """The verdict of a hand-eye solve; error diagnostics (``error_codes``) override the gate."""
    numbers = (
        f"fixed-target consistency {consistency_mean_mm:.3f} mm, {consistency_mean_deg:.4f} deg "
        f"(good < {limits.hand_eye_consistency_good_mm:g} mm, usable up to "
        f"{limits.hand_eye_consistency_max_mm:g} mm and {limits.hand_eye_consistency_max_deg:g} "
        "deg)"
    )
    if error_codes:
        return Verdict(
            "not trustworthy", "verdict-error", f"error diagnostics: {', '.join(error_codes)}"
        )
    gate = grade_hand_eye(consistency_mean_mm, consistency_mean_deg, limits)
    return Verdict(
        HAND_EYE_WORDS[gate.grade],
        _CSS.get(gate.grade, "verdict-poor"),
        f"{numbers}; {_gate_detail(gate)}",
    )


def intrinsics_verdict(rms_px: float, limits: GateThresholds) -> Verdict:
    """The verdict of an intrinsics solve with reprojection RMS ``rms_px``."""
    gate = grade_intrinsics(rms_px, limits)
    numbers = (
        f"RMS reprojection {rms_px:.4f} px (good < {limits.intrinsics_rms_good_px:g} px, "
        f"acceptable up to {limits.intrinsics_rms_max_px:g} px)"
    )
    return Verdict(
        INTRINSICS_WORDS[gate.grade],
        _CSS.get(gate.grade, "verdict-poor"),
        f"{numbers}; {_gate_detail(gate)}",
    )
