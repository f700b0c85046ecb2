"""The metrics contract read back from an injected registry, and promtool on a real exposition."""

from __future__ import annotations

import math
import shutil
import subprocess

import numpy as np
import pytest
from prometheus_client import REGISTRY, CollectorRegistry, generate_latest

from monitor.check.metrics import PICK_LOG_METRICS, CalibrationInfo, MonitorMetrics, RestoredCheck
from registry.core.drift import (
    CheckOutcome,
    Drift,
    DriftThresholds,
    FailureReason,
    NoiseFloor,
    Verdict,
    failed_check,
)
from tests.conftest import require_service

CAM = "24051234"
TH = DriftThresholds(warn_mm=0.3, alarm_mm=1.0, warn_deg=0.05, alarm_deg=0.1)
FLOOR = NoiseFloor(2e-4, 3e-5, 4e-4, 1e-4, 4e-5, 8e-5)
T0_NS = 1_765_584_000_000_000_000  # 2025-12-13T00:00:00Z


def make() -> tuple[CollectorRegistry, MonitorMetrics]:
    reg = CollectorRegistry()
    m = MonitorMetrics(reg, version="0.1.0", opencv="5.1.0", python="3.11.2")
    m.configure_camera(CAM, interval_s=8 * 3600, thresholds=TH, floor=FLOOR)
    return reg, m


def outcome(verdict: Verdict, t_m: float = 4e-4, r_rad: float = 1e-4) -> CheckOutcome:
    drift = Drift(np.array([t_m, 0, 0]), np.array([0, 0, r_rad]), np.eye(6), 30.0, 2.0)
    return CheckOutcome(verdict, None, "", drift, FLOOR, 0.04)


def v(reg: CollectorRegistry, name: str, **labels: str) -> float | None:
    return reg.get_sample_value(name, labels)


def test_check_sets_last_check_series() -> None:
    reg, m = make()
    m.observe_check(CAM, outcome(Verdict.WARN), T0_NS, 0.42)
    assert v(reg, "calwatch_check_verdict", camera=CAM, verdict="warn") == 1.0
    for other in ("ok", "alarm", "failed", "uncommissioned"):
        assert v(reg, "calwatch_check_verdict", camera=CAM, verdict=other) == 0.0
    assert v(reg, "calwatch_checks_total", camera=CAM, result="warn") == 1.0
    assert v(reg, "calwatch_checks_total", camera=CAM, result="ok") == 0.0  # pre-created
    assert v(reg, "calwatch_drift_translation_meters", camera=CAM) == pytest.approx(4e-4)
    assert v(reg, "calwatch_drift_rotation_radians", camera=CAM) == pytest.approx(1e-4)
    assert v(reg, "calwatch_drift_noise_floor_meters", camera=CAM) == pytest.approx(2e-4)
    assert v(reg, "calwatch_last_check_timestamp_seconds", camera=CAM) == pytest.approx(T0_NS / 1e9)
    assert v(reg, "calwatch_last_successful_check_timestamp_seconds", camera=CAM) == pytest.approx(
        T0_NS / 1e9
    )
    assert v(reg, "calwatch_check_duration_seconds_count", camera=CAM) == 1.0
    assert v(reg, "calwatch_check_interval_seconds", camera=CAM) == 8 * 3600
    assert v(reg, "calwatch_drift_threshold_meters", camera=CAM, level="alarm") == pytest.approx(
        1e-3
    )
    assert v(reg, "calwatch_drift_threshold_radians", camera=CAM, level="warn") == pytest.approx(
        math.radians(0.05)
    )


def test_failed_check_keeps_last_success_and_counts_the_reason() -> None:
    reg, m = make()
    m.observe_check(CAM, outcome(Verdict.OK), T0_NS, 0.3)
    later = T0_NS + 3600 * 10**9
    m.observe_check(CAM, failed_check(FailureReason.FIDUCIAL_NOT_FOUND, "occluded"), later, 0.2)
    assert v(reg, "calwatch_check_verdict", camera=CAM, verdict="failed") == 1.0
    assert v(reg, "calwatch_check_verdict", camera=CAM, verdict="ok") == 0.0
    assert v(reg, "calwatch_check_failures_total", camera=CAM, reason="fiducial-not-found") == 1.0
    assert v(reg, "calwatch_check_failures_total", camera=CAM, reason="camera-unavailable") == 0.0
    assert v(reg, "calwatch_last_check_timestamp_seconds", camera=CAM) == pytest.approx(later / 1e9)
    assert v(reg, "calwatch_last_successful_check_timestamp_seconds", camera=CAM) == pytest.approx(
        T0_NS / 1e9
    )
    assert v(reg, "calwatch_drift_translation_meters", camera=CAM) == pytest.approx(4e-4)


def test_restore_reexports_the_database_state() -> None:
    reg, m = make()
    m.restore(CAM, RestoredCheck(Verdict.ALARM, T0_NS, None, 1.2e-3, 2e-4), T0_NS)
    assert v(reg, "calwatch_check_verdict", camera=CAM, verdict="alarm") == 1.0
    assert v(reg, "calwatch_last_successful_check_timestamp_seconds", camera=CAM) == pytest.approx(
        T0_NS / 1e9
    )
    assert v(reg, "calwatch_drift_translation_meters", camera=CAM) == pytest.approx(1.2e-3)
    assert v(reg, "calwatch_checks_total", camera=CAM, result="alarm") == 0.0
    reg2, m2 = make()
    m2.restore("other", None, None)
    assert v(reg2, "calwatch_last_successful_check_timestamp_seconds", camera="other") == 0.0


def test_calibration_info_keeps_streams_of_one_kind_apart_by_part() -> None:
    # The fiducial's reference and the second fiducial's (part "verify"), or two grasps, can
    # both be at version 1: each is its own series, with its own stale flag.
    reg, m = make()
    m.set_calibrations(
        [
            CalibrationInfo("fiducial-reference", CAM, "lm8hc", "1", False),
            CalibrationInfo("fiducial-reference", CAM, "lm8hc", "1", True, part="verify"),
        ]
    )
    labels = {
        "kind": "fiducial-reference",
        "camera": CAM,
        "lens": "lm8hc",
        "version": "1",
        "provisional": "false",
    }
    assert v(reg, "calwatch_calibration_info", **labels, part="", stale="false") == 1.0
    assert v(reg, "calwatch_calibration_info", **labels, part="verify", stale="true") == 1.0


def test_calibration_info_replaces_old_versions_and_build_info() -> None:
    reg, m = make()
    m.set_calibrations([CalibrationInfo("intrinsics", CAM, "lm8hc", "3", False)])
    m.set_calibrations(
        [
            CalibrationInfo("intrinsics", CAM, "lm8hc", "4", False),
            CalibrationInfo("hand-eye", CAM, "lm8hc", "2", True, provisional=True),
        ]
    )
    labels = {
        "kind": "intrinsics",
        "camera": CAM,
        "lens": "lm8hc",
        "part": "",
        "stale": "false",
        "provisional": "false",
    }
    assert v(reg, "calwatch_calibration_info", **labels, version="3") is None
    assert v(reg, "calwatch_calibration_info", **labels, version="4") == 1.0
    assert (
        v(
            reg,
            "calwatch_calibration_info",
            kind="hand-eye",
            camera=CAM,
            lens="lm8hc",
            part="",
            version="2",
            stale="true",
            provisional="true",
        )
        == 1.0
    )
    assert v(reg, "calwatch_build_info", version="0.1.0", opencv="5.1.0", python="3.11.2") == 1.0


def test_registry_is_injected_not_global() -> None:
    before = {m.name for m in REGISTRY.collect()}
    make()
    make()  # a second monitor in the same process must not collide
    assert not any(n.startswith("calwatch_") for n in {m.name for m in REGISTRY.collect()} - before)


def test_pick_log_metrics_are_not_defined_here() -> None:
    reg, _ = make()
    names = {s.name for fam in reg.collect() for s in fam.samples}
    assert not names & set(PICK_LOG_METRICS)


def test_value_series_carry_no_version_labels() -> None:
    reg, m = make()
    m.observe_check(CAM, outcome(Verdict.OK), T0_NS, 0.3)
    for fam in reg.collect():
        if fam.name in ("calwatch_calibration_info", "calwatch_build_info"):
            continue
        for s in fam.samples:
            assert set(s.labels) <= {"camera", "verdict", "result", "reason", "level", "le"}, s


def test_bad_interval_is_refused() -> None:
    _, m = make()
    with pytest.raises(ValueError, match="check interval 0 s"):
        m.configure_camera(CAM, interval_s=0, thresholds=TH)


def test_promtool_accepts_the_exposition() -> None:
    promtool = shutil.which("promtool")
    require_service(promtool is not None, "promtool not installed (Debian package prometheus)")
    reg, m = make()
    m.observe_check(CAM, outcome(Verdict.ALARM), T0_NS, 0.6)
    m.observe_check(CAM, failed_check(FailureReason.CAMERA_UNAVAILABLE, "gone"), T0_NS + 1, 0.1)
    m.set_calibrations([CalibrationInfo("hand-eye", CAM, "lm8hc", "2", True)])
    text = generate_latest(reg)
    assert b"calwatch_checks_total" in text
    res = subprocess.run(
        [str(promtool), "check", "metrics"],
        input=text,
        capture_output=True,
        timeout=30,
        check=False,
    )
    assert res.returncode == 0, res.stdout.decode() + res.stderr.decode()
    assert res.stdout.strip() == b"" and res.stderr.strip() == b"", res.stderr.decode()


def test_promtool_would_catch_a_naming_mistake() -> None:
    # Proves the test above can fail: the same check rejects non-base units and bare counters.
    promtool = shutil.which("promtool")
    require_service(promtool is not None, "promtool not installed (Debian package prometheus)")
    bad = (
        b"# HELP calwatch_drift_milliseconds x\n# TYPE calwatch_drift_milliseconds gauge\n"
        b"calwatch_drift_milliseconds 1\n"
    )
    res = subprocess.run(
        [str(promtool), "check", "metrics"], input=bad, capture_output=True, check=False
    )
    assert res.returncode != 0
    assert b'base unit "seconds"' in res.stdout + res.stderr
