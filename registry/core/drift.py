"""Drift of the fiducial in the base frame against its commissioning reference, and the verdict.

The drift is ``measured - reference`` in the ``base`` frame: translation ``dt`` (3,) m of the
fiducial origin and rotation ``dtheta`` (3,) rad, the rotation vector of ``R_meas R_ref^T``. Its
covariance is the sum of the two measurements' (independent corner noise; the calibration set is
the same for both, or the check is ``uncommissioned``).

The verdict is two questions, asked per channel (translation, rotation):

1. **Is the drift real?** ``dt^T Cov^-1 dt`` is ``3 F(3, dof)`` without drift (chi-square(3)
   if the covariance were known; it is estimated from the corner noise with ``dof`` degrees of
   freedom, Welch-Satterthwaite over check and reference); the drift is significant when it
   exceeds the ``1 - alpha/2`` quantile (alpha = ``false_alarm_rate``, split between the
   channels), so pure noise gives a non-``ok`` verdict with probability <= alpha whatever the
   thresholds. This test is direction-aware: a single-marker fiducial is ~10x
   noisier along the optical axis than across it, and a Euclidean threshold cannot be both
   sensitive across and quiet along.
2. **Does it matter?** A significant drift whose magnitude reaches ``alarm_mm``/``alarm_deg``
   is ``alarm``, one reaching ``warn_mm``/``warn_deg`` is ``warn``, else ``ok``.

The **noise floor** is the minimum detectable drift: the magnitude a drift must have to be
flagged significant with probability ``detection_probability`` (default 0.99) at the configured
false-alarm rate, along the worst (and best) axis of the drift covariance (non-central F). A
threshold below the worst-axis floor is reported when thresholds are configured
(:func:`threshold_warnings`): drifts between the threshold and the floor would not be reliably
seen in the worst direction.

A check takes at least :data:`MIN_FRAMES_PER_CHECK` (2) frames. Its covariance is estimated from
the frame-to-frame scatter of the corners; one frame has none, only the PnP residuals of its
own corners (``M - 3`` = 1 dof per axis for a square marker, static misfit included), so the
critical value of ``3 F(3, dof)`` at ``dof`` ~ 2 is in the thousands and the minimum detectable
drift is centimetres (measured on ``sim:demo``: 8-41 mm where 2 frames give 1.2 mm), or beyond
any bracket. Borrowing the commissioned covariance instead would assume the very thing a check
must measure (the noise today: vibration, blur, light), and one frame has no outlier rejection,
so a single misdetection would be the verdict: neither is an honest check.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation
from scipy.stats import chi2, ncf, ncx2
from scipy.stats import f as f_dist

from registry.core.fiducial_measurement import FiducialMeasurement
from registry.errors import InvalidInput

__all__ = [
    "MAX_FRAMES_PER_CHECK",
    "MIN_FRAMES_PER_CHECK",
    "CalibrationVersions",
    "CheckOutcome",
    "Drift",
    "DriftThresholds",
    "FailureReason",
    "NoiseFloor",
    "ThresholdWarning",
    "Verdict",
    "commissioning_problem",
    "configuration_check",
    "critical_value",
    "effective_dof",
    "evaluate_check",
    "failed_check",
    "measure_drift",
    "minimum_detectable_drift",
    "noise_floor",
    "predict_check_cov",
    "required_noncentrality",
    "threshold_warnings",
    "uncommissioned_check",
]

Array = NDArray[np.float64]

MIN_FRAMES_PER_CHECK = 2
"""Fewest frames a check may take (module docstring: one frame cannot estimate its own noise)."""
MAX_FRAMES_PER_CHECK = 100
"""Most frames a check may take (a bound on the time and memory of one check)."""
MAX_NONCENTRALITY = 1e9
"""Upper end of the search for :func:`required_noncentrality` (a drift of 3e4 sigma)."""


class Verdict(StrEnum):
    """Outcome of one fiducial check (the values are the metric label values)."""

    OK = "ok"
    WARN = "warn"
    ALARM = "alarm"
    FAILED = "failed"
    UNCOMMISSIONED = "uncommissioned"


class FailureReason(StrEnum):
    """Why a check is ``failed`` (the values are metric label values and log words)."""

    CAMERA_UNAVAILABLE = "camera-unavailable"
    CORRUPTED_FRAME = "corrupted-frame"
    # frames of one check repeat exactly (monitor.check.frozen_frames)
    FROZEN_FRAMES = "frozen-frames"
    FRAME_SIZE_MISMATCH = "frame-size-mismatch"
    FIDUCIAL_NOT_FOUND = "fiducial-not-found"
    FIDUCIAL_UNSTABLE = "fiducial-unstable"
    POSE_NOT_FOUND = "pose-not-found"
    REPROJECTION_TOO_HIGH = "reprojection-too-high"
    NO_ROBOT_POSE = "no-robot-pose"
    NO_HAND_EYE = "no-hand-eye"
    NO_INTRINSICS = "no-intrinsics"
    INTERNAL_ERROR = "internal-error"  # the check itself crashed (a defect; logged with traceback)


_SEVERITY = {Verdict.OK: 0, Verdict.WARN: 1, Verdict.ALARM: 2}


class DriftThresholds(BaseModel):
    """Drift thresholds at the edge (mm, deg) and the statistics behind the verdict.

    ``warn_mm < alarm_mm`` and ``warn_deg < alarm_deg``; ``false_alarm_rate`` is the probability
    that a check without drift is not ``ok``; ``max_reprojection_px`` fails a check whose corners
    do not fit a rigid fiducial (blur, occlusion, wrong intrinsics).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    warn_mm: float = Field(0.5, gt=0)
    alarm_mm: float = Field(1.0, gt=0)
    warn_deg: float = Field(0.05, gt=0)
    alarm_deg: float = Field(0.1, gt=0)
    false_alarm_rate: float = Field(1e-3, gt=0, lt=0.5)
    detection_probability: float = Field(0.99, gt=0.5, lt=1)
    max_reprojection_px: float = Field(1.0, gt=0)

    @model_validator(mode="after")
    def _ordered(self) -> DriftThresholds:
        if self.warn_mm >= self.alarm_mm:
            raise ValueError(f"warn_mm {self.warn_mm} must be below alarm_mm {self.alarm_mm}")
        if self.warn_deg >= self.alarm_deg:
            raise ValueError(f"warn_deg {self.warn_deg} must be below alarm_deg {self.alarm_deg}")
        return self

    @property
    def warn_m(self) -> float:
        return self.warn_mm / 1000.0

    @property
    def alarm_m(self) -> float:
        return self.alarm_mm / 1000.0

    @property
    def warn_rad(self) -> float:
        return math.radians(self.warn_deg)

    @property
    def alarm_rad(self) -> float:
        return math.radians(self.alarm_deg)


@dataclass(frozen=True)
class CalibrationVersions:
    """The calibration versions a fiducial measurement goes through (ids or content hashes)."""

    intrinsics: str
    hand_eye: str


@dataclass(frozen=True)
class Drift:
    """Drift in ``base``: ``translation_m`` (3,) m, ``rotation_rad`` (3,) rad (rotation vector),
    ``cov`` (6, 6) of ``(dtheta, dt)``; ``*_stat``: the Mahalanobis squares, chi-square(3)
    without drift."""

    translation_m: Array = field(repr=False)
    rotation_rad: Array = field(repr=False)
    cov: Array = field(repr=False)
    translation_stat: float
    rotation_stat: float
    dof: float = math.inf

    def critical(self, false_alarm_rate: float) -> float:
        """Critical value of either ``*_stat`` at ``false_alarm_rate`` (split over the two)."""
        return critical_value(false_alarm_rate, self.dof)

    @property
    def translation_norm_m(self) -> float:
        return float(np.linalg.norm(self.translation_m))

    @property
    def rotation_angle_rad(self) -> float:
        return float(np.linalg.norm(self.rotation_rad))

    @property
    def translation_mm(self) -> float:
        return 1000.0 * self.translation_norm_m

    @property
    def rotation_deg(self) -> float:
        return math.degrees(self.rotation_angle_rad)


@dataclass(frozen=True)
class NoiseFloor:
    """Minimum detectable drift at the false-alarm rate and detection probability: worst and
    best axis of the drift covariance (m, rad), and the 1-sigma of the worst axis."""

    translation_worst_m: float
    translation_best_m: float
    rotation_worst_rad: float
    rotation_best_rad: float
    translation_sigma_m: float
    rotation_sigma_rad: float


@dataclass(frozen=True)
class CheckOutcome:
    """One check's verdict; ``reason`` for ``failed``; ``detail`` a human line; ``drift`` and
    ``floor`` when the fiducial was measured."""

    verdict: Verdict
    reason: FailureReason | None = None
    detail: str = ""
    drift: Drift | None = None
    floor: NoiseFloor | None = None
    rms_px: float | None = None


@dataclass(frozen=True)
class ThresholdWarning:
    """A configured threshold below what the measurement can detect (reported at start-up)."""

    threshold: str
    value: float
    floor: float
    unit: str

    @property
    def message(self) -> str:
        return (
            f"{self.threshold} = {self.value:.4g} {self.unit} is below the noise floor "
            f"{self.floor:.4g} {self.unit} (worst axis): drifts in between are not reliably "
            "detected; raise the threshold, take more frames per check or use a larger fiducial"
        )


def _stat(x: Array, C: Array) -> float:
    return float(x @ np.linalg.solve(C, x))


def measure_drift(measured: FiducialMeasurement, reference: FiducialMeasurement) -> Drift:
    """Drift of ``measured`` from ``reference``: both must be ``T_base_fid``."""
    for m in (measured, reference):
        if (m.T.parent, m.T.child) != ("base", "fid"):
            raise InvalidInput(f"drift needs T_base_fid measurements, got {m.T.name}")
    dt = measured.T.t - reference.T.t
    dtheta = Rotation.from_matrix(measured.T.R @ reference.T.R.T).as_rotvec()
    C = measured.cov + reference.cov
    # Half the corner-noise dof: the radial and tangential variances are estimated apart.
    dof = effective_dof(
        (float(np.trace(measured.cov[3:, 3:])), measured.dof / 2.0),
        (float(np.trace(reference.cov[3:, 3:])), reference.dof / 2.0),
    )
    return Drift(dt, dtheta, C, _stat(dt, C[3:, 3:]), _stat(dtheta, C[:3, :3]), dof)


def effective_dof(*parts: tuple[float, float]) -> float:
    """Welch-Satterthwaite degrees of freedom of a sum of estimated variances ``(var, dof)``."""
    total = sum(v for v, _ in parts)
    denom = sum(v**2 / d for v, d in parts if d > 0 and math.isfinite(d))
    return math.inf if denom == 0 else total**2 / denom


def critical_value(false_alarm_rate: float, dof: float = math.inf) -> float:
    """Critical value of the Mahalanobis square of a 3-D drift at ``false_alarm_rate / 2``.

    The covariance is estimated from the corner noise with ``dof`` degrees of freedom, so the
    statistic is ``3 F(3, dof)`` (Hotelling), not chi-square(3): with N = 5 frames (~30 dof) the
    chi-square quantile would false-alarm ~6x more often than asked (measured: 0.6 % for 0.1 %).
    """
    if not math.isfinite(dof) or dof > 1e6:
        return float(chi2.isf(false_alarm_rate / 2.0, 3))
    return 3.0 * float(f_dist.isf(false_alarm_rate / 2.0, 3, dof))


@functools.lru_cache(maxsize=256)
def required_noncentrality(
    false_alarm_rate: float, detection_probability: float, dof: float = math.inf
) -> float:
    """Non-centrality at which the test of :func:`critical_value` reaches
    ``detection_probability`` (non-central chi-square, or non-central F for finite ``dof``)."""
    c = critical_value(false_alarm_rate, dof)
    finite = math.isfinite(dof) and dof <= 1e6

    def power_gap(lam: float) -> float:
        p = ncf.sf(c / 3.0, 3, dof, lam) if finite else ncx2.sf(c, 3, lam)
        return float(p) - detection_probability

    # The power grows with the non-centrality; with few dof it needs a large one: widen the
    # bracket until it holds the root (brentq raises a bare ValueError otherwise).
    hi = 1e5
    while power_gap(hi) < 0:
        if hi >= MAX_NONCENTRALITY:
            raise InvalidInput(
                f"a drift test with {dof:.3g} degrees of freedom cannot reach detection "
                f"probability {detection_probability} at false-alarm rate {false_alarm_rate} "
                f"(non-centrality over {MAX_NONCENTRALITY:.0e}): take more frames per check"
            )
        hi = min(hi * 10.0, MAX_NONCENTRALITY)
    return float(brentq(power_gap, 1e-9, hi))


def minimum_detectable_drift(
    cov3: Array, false_alarm_rate: float, detection_probability: float, dof: float = math.inf
) -> tuple[float, float]:
    """Smallest drift magnitude (worst axis, best axis) of a 3-D channel with covariance ``cov3``
    (3, 3) that the test at ``false_alarm_rate / 2`` (see :func:`critical_value`) flags with
    probability ``detection_probability``. Units are those of ``sqrt(cov3)``."""
    lam = required_noncentrality(false_alarm_rate, detection_probability, round(dof, 1))
    ev = np.clip(np.linalg.eigvalsh(cov3), 0.0, None)
    return float(np.sqrt(lam * ev[-1])), float(np.sqrt(lam * ev[0]))


def noise_floor(cov: Array, thresholds: DriftThresholds, dof: float = math.inf) -> NoiseFloor:
    """:class:`NoiseFloor` of a drift covariance ``cov`` (6, 6) of ``(dtheta, dt)`` estimated
    with ``dof`` degrees of freedom."""
    a, p = thresholds.false_alarm_rate, thresholds.detection_probability
    tw, tb = minimum_detectable_drift(cov[3:, 3:], a, p, dof)
    rw, rb = minimum_detectable_drift(cov[:3, :3], a, p, dof)
    t_sig = float(np.sqrt(max(np.linalg.eigvalsh(cov[3:, 3:])[-1], 0.0)))
    r_sig = float(np.sqrt(max(np.linalg.eigvalsh(cov[:3, :3])[-1], 0.0)))
    return NoiseFloor(tw, tb, rw, rb, t_sig, r_sig)


def predict_check_cov(reference: FiducialMeasurement, n_frames: int) -> Array:
    """Drift covariance (6, 6) expected for a check of ``n_frames`` against ``reference``: the
    same scene, so a check's covariance is the reference's scaled by its frame count."""
    if n_frames < MIN_FRAMES_PER_CHECK:
        raise InvalidInput(
            f"frames per check {n_frames}: expected >= {MIN_FRAMES_PER_CHECK} (one frame cannot "
            "estimate its own noise)"
        )
    return reference.cov * (1.0 + reference.n_frames / n_frames)


def threshold_warnings(thresholds: DriftThresholds, floor: NoiseFloor) -> list[ThresholdWarning]:
    """The thresholds that lie below the worst-axis noise floor (empty when all are above)."""
    out = []
    t_mm = 1000.0 * floor.translation_worst_m
    r_deg = math.degrees(floor.rotation_worst_rad)
    for name, value in (("warn_mm", thresholds.warn_mm), ("alarm_mm", thresholds.alarm_mm)):
        if value < t_mm:
            out.append(ThresholdWarning(name, value, t_mm, "mm"))
    for name, value in (("warn_deg", thresholds.warn_deg), ("alarm_deg", thresholds.alarm_deg)):
        if value < r_deg:
            out.append(ThresholdWarning(name, value, r_deg, "deg"))
    return out


def configuration_check(
    reference: FiducialMeasurement, n_frames: int, thresholds: DriftThresholds
) -> tuple[NoiseFloor, list[ThresholdWarning]]:
    """The noise floor a check of ``n_frames`` against ``reference`` will have, and the
    thresholds below it: what the monitor reports (log line, metric) when it is configured or
    commissioned, before any check can false-alarm."""
    cov = predict_check_cov(reference, n_frames)
    # A check's corner noise has M (N - 1) dof per axis where the reference has M (N_ref - 1).
    n_ref = reference.n_frames
    check_dof = reference.dof * (n_frames - 1) / (n_ref - 1) if n_ref > 1 else reference.dof
    tr = float(np.trace(reference.cov[3:, 3:]))
    dof = effective_dof((tr * n_ref / n_frames, check_dof / 2.0), (tr, reference.dof / 2.0))
    floor = noise_floor(cov, thresholds, dof)
    return floor, threshold_warnings(thresholds, floor)


def _level(significant: bool, magnitude: float, warn: float, alarm: float) -> Verdict:
    if not significant or magnitude < warn:
        return Verdict.OK
    return Verdict.ALARM if magnitude >= alarm else Verdict.WARN


def evaluate_check(
    measured: FiducialMeasurement, reference: FiducialMeasurement, thresholds: DriftThresholds
) -> CheckOutcome:
    """Verdict of a measured ``T_base_fid`` against the commissioning reference."""
    if measured.rms_px > thresholds.max_reprojection_px:
        return failed_check(
            FailureReason.REPROJECTION_TOO_HIGH,
            f"reprojection RMS {measured.rms_px:.3f} px exceeds "
            f"{thresholds.max_reprojection_px} px",
        )
    drift = measure_drift(measured, reference)
    floor = noise_floor(drift.cov, thresholds, drift.dof)
    c = drift.critical(thresholds.false_alarm_rate)
    v_t = _level(
        drift.translation_stat > c, drift.translation_norm_m, thresholds.warn_m, thresholds.alarm_m
    )
    v_r = _level(
        drift.rotation_stat > c, drift.rotation_angle_rad, thresholds.warn_rad, thresholds.alarm_rad
    )
    verdict = max(v_t, v_r, key=_SEVERITY.__getitem__)
    detail = (
        f"drift {drift.translation_mm:.3f} mm (chi2 {drift.translation_stat:.1f}), "
        f"{drift.rotation_deg:.4f} deg (chi2 {drift.rotation_stat:.1f}); critical {c:.1f}; "
        f"floor {1000 * floor.translation_worst_m:.3f} mm, "
        f"{math.degrees(floor.rotation_worst_rad):.4f} deg"
    )
    return CheckOutcome(verdict, None, detail, drift, floor, measured.rms_px)


def failed_check(reason: FailureReason, detail: str) -> CheckOutcome:
    """A check that produced no measurement, with its reason."""
    return CheckOutcome(Verdict.FAILED, reason, detail)


def uncommissioned_check(detail: str) -> CheckOutcome:
    """A check without a reference valid for the active calibration set."""
    return CheckOutcome(Verdict.UNCOMMISSIONED, None, detail)


def commissioning_problem(
    reference_set: CalibrationVersions | None, active_set: CalibrationVersions
) -> str | None:
    """Why the reference is not valid for ``active_set`` (``None`` when it is).

    A reference measured through other intrinsics or another hand-eye is not compared: a new
    calibration would otherwise show as a drift alarm.
    """
    if reference_set is None:
        return "no fiducial reference: run `calwatch monitor commission`"
    changed = [
        f"{name} {ref} -> {act}"
        for name, ref, act in (
            ("intrinsics", reference_set.intrinsics, active_set.intrinsics),
            ("hand-eye", reference_set.hand_eye, active_set.hand_eye),
        )
        if ref != act
    ]
    if changed:
        return (
            "fiducial reference was measured through another calibration set ("
            + ", ".join(changed)
            + "): re-commission"
        )
    return None
