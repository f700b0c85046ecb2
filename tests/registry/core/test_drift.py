"""Drift, verdicts and the noise floor on hand-built measurements (exact, no images)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError
from scipy.stats import chi2, f, ncx2

from registry.core.drift import (
    CalibrationVersions,
    DriftThresholds,
    FailureReason,
    Verdict,
    commissioning_problem,
    evaluate_check,
    failed_check,
    measure_drift,
    minimum_detectable_drift,
    noise_floor,
    predict_check_cov,
    threshold_warnings,
    uncommissioned_check,
)
from registry.core.fiducial_measurement import FiducialMeasurement
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.rotations import R_from_rotvec
from registry.errors import InvalidInput

T_REF = T_from_R_t(R_from_rotvec([0.1, 0.2, 0.3]), [0.5, -0.2, 0.1])
SIG_T = np.array([1e-5, 1e-5, 1e-4])  # m: lateral 10 um, depth 100 um (single marker)
SIG_R = np.array([2e-4, 2e-4, 5e-5])  # rad
TH = DriftThresholds(warn_mm=0.2, alarm_mm=0.5, warn_deg=0.05, alarm_deg=0.1)


def meas(
    dt: tuple[float, float, float] = (0, 0, 0),
    drot: tuple = (0, 0, 0),
    scale: float = 1.0,
    rms: float = 0.05,
    n: int = 5,
) -> FiducialMeasurement:
    T = T_from_R_t(R_from_rotvec(drot) @ T_REF[:3, :3], T_REF[:3, 3] + np.asarray(dt))
    cov = np.diag(np.r_[SIG_R, SIG_T] ** 2) * scale**2
    return FiducialMeasurement(
        FramedTransform("base", "fid", T), cov, 0.03, (0.025, 0.035), 32, rms, (True,) * n
    )


def test_drift_values_and_units() -> None:
    d = measure_drift(meas(dt=(3e-4, -4e-4, 0.0), drot=(0.0, 0.0, math.radians(0.02))), meas())
    assert d.translation_mm == pytest.approx(0.5)
    assert d.rotation_deg == pytest.approx(0.02)
    np.testing.assert_allclose(d.translation_m, [3e-4, -4e-4, 0.0], atol=1e-15)
    np.testing.assert_allclose(d.cov, 2 * meas().cov)


@pytest.mark.parametrize(
    ("dt", "drot", "verdict"),
    [
        ((0.0, 0.0, 0.0), (0, 0, 0), Verdict.OK),
        ((3e-4, 0.0, 0.0), (0, 0, 0), Verdict.WARN),  # 0.3 mm lateral: 21 sigma, above warn
        ((6e-4, 0.0, 0.0), (0, 0, 0), Verdict.ALARM),
        ((1e-4, 0.0, 0.0), (0, 0, 0), Verdict.OK),  # significant (7 sigma) but below warn
        ((0.0, 0.0, 3e-4), (0, 0, 0), Verdict.OK),  # 0.3 mm along the noisy axis: 2 sigma
        ((0.0, 0.0, 1e-3), (0, 0, 0), Verdict.ALARM),  # 1 mm along it: 7 sigma
        ((0.0, 0.0, 0.0), (0, 0, math.radians(0.07)), Verdict.WARN),
        ((0.0, 0.0, 0.0), (0, 0, math.radians(0.2)), Verdict.ALARM),
        ((0.0, 0.0, 0.0), (math.radians(0.06), 0, 0), Verdict.OK),  # tilt: 0.06 deg, 3.7 sigma
        ((3e-4, 0.0, 0.0), (0, 0, math.radians(0.2)), Verdict.ALARM),  # worst channel wins
    ],
)
def test_verdicts(dt: tuple, drot: tuple, verdict: Verdict) -> None:
    out = evaluate_check(meas(dt, drot), meas(), TH)
    assert out.verdict is verdict, out.detail
    assert out.reason is None and out.drift is not None and out.floor is not None


def test_a_large_but_insignificant_drift_is_not_an_alarm() -> None:
    out = evaluate_check(meas(dt=(6e-4, 0, 0), scale=100.0), meas(scale=100.0), TH)
    assert out.verdict is Verdict.OK  # 0.6 mm under 1.4 mm of noise: not evidence of a drift


def test_reprojection_too_high_fails_the_check() -> None:
    out = evaluate_check(meas(rms=1.5), meas(), TH)
    assert out.verdict is Verdict.FAILED
    assert out.reason is FailureReason.REPROJECTION_TOO_HIGH
    assert "1.500 px exceeds 1.0 px" in out.detail


def test_false_alarm_rate_holds_on_gaussian_drifts() -> None:
    rng = np.random.default_rng(0)
    th = DriftThresholds(warn_mm=0.01, alarm_mm=0.02, warn_deg=0.001, alarm_deg=0.002)
    ref = meas()
    C = np.diag(np.r_[SIG_R, SIG_T] ** 2)
    alarms = 0
    for _ in range(4000):
        x = rng.multivariate_normal(np.zeros(6), 2 * C)
        alarms += (
            evaluate_check(meas(tuple(x[3:]), tuple(x[:3])), ref, th).verdict is not Verdict.OK
        )
    assert alarms / 4000 <= 0.0025  # alpha = 0.001 (binomial sd 0.0005)


def test_estimated_covariance_uses_hotelling_not_chi_square() -> None:
    from registry.core.drift import critical_value, effective_dof

    assert critical_value(1e-3) == pytest.approx(chi2.isf(5e-4, 3))
    assert critical_value(1e-3, 30.0) == pytest.approx(3 * f.isf(5e-4, 3, 30.0))
    assert critical_value(1e-3, 30.0) > critical_value(1e-3, 300.0) > critical_value(1e-3)
    assert effective_dof((1.0, 10.0), (1.0, 10.0)) == pytest.approx(20.0)
    assert effective_dof((1.0, 10.0), (0.0, 10.0)) == pytest.approx(10.0)
    # Monte Carlo: a covariance estimated with 16 dof gives the stated false-alarm rate with F,
    # and several times more with the chi-square quantile.
    rng = np.random.default_rng(3)
    x = rng.standard_normal((200_000, 3))
    s2 = rng.chisquare(16, 200_000) / 16
    stat = np.sum(x**2, axis=1) / s2
    assert np.mean(stat > critical_value(0.02, 16.0)) == pytest.approx(0.01, rel=0.1)
    assert np.mean(stat > critical_value(0.02)) > 0.02


def test_minimum_detectable_drift_is_detected_at_the_stated_power() -> None:
    cov3 = np.diag(SIG_T**2) * 2
    worst, best = minimum_detectable_drift(cov3, 1e-3, 0.99)
    c = chi2.isf(0.0005, 3)
    assert ncx2.sf(c, 3, (worst / (SIG_T[2] * math.sqrt(2))) ** 2) == pytest.approx(0.99)
    assert best / worst == pytest.approx(0.1)
    assert 5.5 < worst / (SIG_T[2] * math.sqrt(2)) < 7.0  # ~(z_{1-a} + z_power) in 3-D


def test_threshold_below_noise_floor_is_reported() -> None:
    floor = noise_floor(predict_check_cov(meas(n=10), 5), TH)
    assert floor.translation_worst_m == pytest.approx(
        minimum_detectable_drift(np.diag(SIG_T**2) * 3, 1e-3, 0.99)[0]
    )
    warnings = threshold_warnings(TH, floor)
    names = [w.threshold for w in warnings]
    assert names == ["warn_mm", "alarm_mm", "warn_deg", "alarm_deg"]  # 0.96 mm, 0.108 deg
    assert "warn_mm = 0.2 mm is below the noise floor" in warnings[0].message
    quiet = DriftThresholds(warn_mm=1.2, alarm_mm=2.0, warn_deg=0.2, alarm_deg=0.5)
    assert threshold_warnings(quiet, floor) == []


def test_configuration_check_predicts_the_floor_from_the_reference() -> None:
    from registry.core.drift import configuration_check

    floor, warnings = configuration_check(meas(n=10), 5, TH)
    # Check dof 32 * 4/9 / 2, reference 16, Welch-Satterthwaite ~8.4: wider than known noise.
    known = noise_floor(np.diag(np.r_[SIG_R, SIG_T] ** 2) * 3, TH)
    assert 1.2 < floor.translation_worst_m / known.translation_worst_m < 3.0
    assert floor.translation_sigma_m == pytest.approx(known.translation_sigma_m)
    assert [w.threshold for w in warnings][:2] == ["warn_mm", "alarm_mm"]
    more_frames, fewer = configuration_check(meas(n=10), 200, TH)
    assert more_frames.translation_worst_m < floor.translation_worst_m
    assert len(fewer) < len(warnings)


def test_threshold_model_validates() -> None:
    with pytest.raises(ValidationError, match=r"warn_mm 2\.0 must be below alarm_mm 1\.0"):
        DriftThresholds(warn_mm=2.0, alarm_mm=1.0)
    with pytest.raises(ValidationError, match="extra"):
        DriftThresholds(warn_cm=1.0)  # type: ignore[call-arg]
    with pytest.raises(ValidationError):
        DriftThresholds(false_alarm_rate=0.0)


def test_commissioning_problem_names_what_changed() -> None:
    active = CalibrationVersions("intrinsics/3", "hand-eye/5")
    assert commissioning_problem(active, active) is None
    assert "no fiducial reference" in str(commissioning_problem(None, active))
    msg = commissioning_problem(CalibrationVersions("intrinsics/3", "hand-eye/4"), active)
    assert msg is not None and "hand-eye hand-eye/4 -> hand-eye/5" in msg


def test_failed_and_uncommissioned_outcomes() -> None:
    f = failed_check(FailureReason.CAMERA_UNAVAILABLE, "device /dev/video0 gone")
    assert (f.verdict, f.reason, f.drift) == (
        Verdict.FAILED,
        FailureReason.CAMERA_UNAVAILABLE,
        None,
    )
    u = uncommissioned_check("no reference")
    assert (u.verdict, u.reason) == (Verdict.UNCOMMISSIONED, None)
    assert {v.value for v in Verdict} == {"ok", "warn", "alarm", "failed", "uncommissioned"}


def test_drift_needs_base_frame_measurements() -> None:
    m = meas()
    cam = FiducialMeasurement(
        FramedTransform("cam", "fid", T_REF), m.cov, 0.03, (0.03, 0.03), 32, 0.05, (True,)
    )
    with pytest.raises(InvalidInput, match="T_base_fid"):
        measure_drift(cam, m)
    with pytest.raises(InvalidInput, match="frames per check 0"):
        predict_check_cov(m, 0)
