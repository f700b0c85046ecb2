"""The Prometheus metrics contract of the monitor (DESIGN §8), on an injected registry.

Every metric is registered on the ``CollectorRegistry`` passed in, never on the process-global
one, so tests, the daemon and several monitors in one process stay apart. Names carry the
``calwatch_`` prefix and base units (``_meters``, ``_radians``, ``_seconds``: Prometheus'
conventions; degrees and millimetres are for humans, which Grafana and the alert texts convert
to). Labels are bounded: ``camera`` (serial), ``verdict``/``result`` and ``reason`` (enums),
``level`` (``warn``/``alarm``). Calibration versions appear only on the one info metric,
``calwatch_calibration_info``, whose value is always 1.

The pick log defines its own metrics in its module (:data:`PICK_LOG_METRICS`); the alert rules
reference them and this module does not define them twice. Liveness is Prometheus' own ``up``.

The value series describe the **last check** of each camera. After a restart the daemon calls
:meth:`MonitorMetrics.restore` with what the database says, so neither an overdue nor a
resolved alert is faked by the restart.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram

from registry.core.drift import (
    CheckOutcome,
    DriftThresholds,
    FailureReason,
    NoiseFloor,
    Verdict,
)

__all__ = [
    "PICK_LOG_METRICS",
    "CalibrationInfo",
    "MonitorMetrics",
    "RestoredCheck",
]

PICK_LOG_METRICS = (
    "calwatch_picks_logged_total",
    "calwatch_pick_frames_dropped_total",
    "calwatch_picks_dropped_total",
    "calwatch_pick_log_write_errors_total",
    "calwatch_pick_log_queue_depth",
    "calwatch_pick_frames_kept_total",
    "calwatch_pick_frames_skipped_total",
    "calwatch_pick_log_budget_bytes",
    "calwatch_pick_log_used_bytes",
    "calwatch_pick_log_budget_horizon_seconds",
    "calwatch_pick_log_budget_short",
)
"""Defined by the pick-log module; referenced by ``deploy/prometheus/alerts.yml``."""

SUCCESSFUL = frozenset({Verdict.OK, Verdict.WARN, Verdict.ALARM})
"""Verdicts of a check that measured the fiducial (the ones that reset the overdue clock)."""

DURATION_BUCKETS_S = (0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0)


@dataclass(frozen=True)
class CalibrationInfo:
    """One active calibration artefact for ``calwatch_calibration_info``."""

    kind: str
    camera: str
    lens: str
    version: str
    stale: bool
    provisional: bool = False
    """A re-anchored hand-eye not yet confirmed (verify, activate --reason, recalibration)."""
    part: str = ""
    """The stream's part: a grasp's part, ``verify`` for the second fiducial's reference, empty
    otherwise (without it two streams of one kind at the same version share one series)."""


@dataclass(frozen=True)
class RestoredCheck:
    """The last stored check of a camera, as read from the database at start-up.

    ``time_ns``: ns since the epoch, UTC; ``translation_m``/``rotation_rad``: drift magnitudes
    (``None`` when the check measured nothing).
    """

    verdict: Verdict
    time_ns: int
    reason: FailureReason | None = None
    translation_m: float | None = None
    rotation_rad: float | None = None


class MonitorMetrics:
    """The monitor's metrics on ``registry``; ``version``/``opencv``/``python`` for build info."""

    def __init__(
        self, registry: CollectorRegistry, *, version: str, opencv: str, python: str
    ) -> None:
        self.registry = registry
        r = registry
        self.build_info = Gauge(
            "calwatch_build_info",
            "calwatch build: software, OpenCV and Python versions (value 1)",
            ["version", "opencv", "python"],
            registry=r,
        )
        self.build_info.labels(version, opencv, python).set(1)
        self.calibration_info = Gauge(
            "calwatch_calibration_info",
            "Active calibration artefacts; stale=true when solved under other intrinsics, "
            "provisional=true for a re-anchored hand-eye not yet confirmed; part: a grasp's part "
            "or verify (the second fiducial's reference), empty otherwise (value 1)",
            ["kind", "camera", "lens", "part", "version", "stale", "provisional"],
            registry=r,
        )
        self.verdict = Gauge(
            "calwatch_check_verdict",
            "Verdict of the last fiducial check: 1 for the verdict it had, 0 for the others",
            ["camera", "verdict"],
            registry=r,
        )
        self.checks = Counter(
            "calwatch_checks",
            "Fiducial checks run, by result (verdict)",
            ["camera", "result"],
            registry=r,
        )
        self.failures = Counter(
            "calwatch_check_failures",
            "Failed fiducial checks, by reason",
            ["camera", "reason"],
            registry=r,
        )
        self.translation = Gauge(
            "calwatch_drift_translation_meters",
            "Translation drift of the fiducial in the base frame, last check that measured it",
            ["camera"],
            registry=r,
        )
        self.rotation = Gauge(
            "calwatch_drift_rotation_radians",
            "Rotation drift of the fiducial in the base frame, last check that measured it",
            ["camera"],
            registry=r,
        )
        self.floor_t = Gauge(
            "calwatch_drift_noise_floor_meters",
            "Minimum detectable translation drift (worst axis) at the configured false-alarm rate",
            ["camera"],
            registry=r,
        )
        self.floor_r = Gauge(
            "calwatch_drift_noise_floor_radians",
            "Minimum detectable rotation drift (worst axis) at the configured false-alarm rate",
            ["camera"],
            registry=r,
        )
        self.threshold_t = Gauge(
            "calwatch_drift_threshold_meters",
            "Configured translation drift thresholds",
            ["camera", "level"],
            registry=r,
        )
        self.threshold_r = Gauge(
            "calwatch_drift_threshold_radians",
            "Configured rotation drift thresholds",
            ["camera", "level"],
            registry=r,
        )
        self.below_floor = Gauge(
            "calwatch_thresholds_below_noise_floor",
            "Number of configured thresholds below the predicted noise floor",
            ["camera"],
            registry=r,
        )
        self.last_check = Gauge(
            "calwatch_last_check_timestamp_seconds",
            "Time of the last fiducial check, any verdict (seconds since the epoch)",
            ["camera"],
            registry=r,
        )
        self.last_success = Gauge(
            "calwatch_last_successful_check_timestamp_seconds",
            "Time of the last check that measured the fiducial (ok/warn/alarm; 0 = never)",
            ["camera"],
            registry=r,
        )
        self.interval = Gauge(
            "calwatch_check_interval_seconds",
            "Longest scheduled gap between two shift checks; overdue beyond it",
            ["camera"],
            registry=r,
        )
        self.reprojection = Gauge(
            "calwatch_check_reprojection_rms_pixels",
            "RMS reprojection error of the fiducial corners at the last check that measured it",
            ["camera"],
            registry=r,
        )
        self.duration = Histogram(
            "calwatch_check_duration_seconds",
            "Wall time of one fiducial check (capture, detection, pose, storage)",
            ["camera"],
            buckets=DURATION_BUCKETS_S,
            registry=r,
        )

    def configure_camera(
        self,
        camera: str,
        *,
        interval_s: float,
        thresholds: DriftThresholds,
        floor: NoiseFloor | None = None,
        thresholds_below_floor: int = 0,
    ) -> None:
        """Export a camera's configuration and zero its counters (so ``increase()`` works from
        the first check). ``interval_s``: longest gap between scheduled shifts, seconds."""
        if not (math.isfinite(interval_s) and interval_s > 0):
            raise ValueError(f"check interval {interval_s!r} s: expected a positive duration")
        for v in Verdict:
            self.checks.labels(camera, v.value)
        for reason in FailureReason:
            self.failures.labels(camera, reason.value)
        self.interval.labels(camera).set(interval_s)
        self.threshold_t.labels(camera, "warn").set(thresholds.warn_m)
        self.threshold_t.labels(camera, "alarm").set(thresholds.alarm_m)
        self.threshold_r.labels(camera, "warn").set(thresholds.warn_rad)
        self.threshold_r.labels(camera, "alarm").set(thresholds.alarm_rad)
        self.below_floor.labels(camera).set(thresholds_below_floor)
        if floor is not None:
            self._set_floor(camera, floor)

    def _set_floor(self, camera: str, floor: NoiseFloor) -> None:
        self.floor_t.labels(camera).set(floor.translation_worst_m)
        self.floor_r.labels(camera).set(floor.rotation_worst_rad)

    def _set_verdict(self, camera: str, verdict: Verdict) -> None:
        for v in Verdict:
            self.verdict.labels(camera, v.value).set(1.0 if v is verdict else 0.0)

    def observe_check(
        self, camera: str, outcome: CheckOutcome, time_ns: int, duration_s: float
    ) -> None:
        """Record one finished check at ``time_ns`` (ns since the epoch) taking ``duration_s``."""
        t_s = time_ns / 1e9
        self._set_verdict(camera, outcome.verdict)
        self.checks.labels(camera, outcome.verdict.value).inc()
        if outcome.reason is not None:
            self.failures.labels(camera, outcome.reason.value).inc()
        self.last_check.labels(camera).set(t_s)
        if outcome.verdict in SUCCESSFUL:
            self.last_success.labels(camera).set(t_s)
        if outcome.drift is not None:
            self.translation.labels(camera).set(outcome.drift.translation_norm_m)
            self.rotation.labels(camera).set(outcome.drift.rotation_angle_rad)
        if outcome.floor is not None:
            self._set_floor(camera, outcome.floor)
        if outcome.rms_px is not None:
            self.reprojection.labels(camera).set(outcome.rms_px)
        self.duration.labels(camera).observe(duration_s)

    def restore(
        self, camera: str, last_check: RestoredCheck | None, last_success_ns: int | None
    ) -> None:
        """Re-export the state the database holds after a restart (counters stay at zero:
        Prometheus handles counter resets).

        ``last_success_ns``: the last check that measured the fiducial, or the commissioning
        time when no check has yet; ``None`` exports 0 (never), which the overdue alert treats
        as overdue.
        """
        self.last_success.labels(camera).set(
            0.0 if last_success_ns is None else last_success_ns / 1e9
        )
        if last_check is None:
            return
        self._set_verdict(camera, last_check.verdict)
        self.last_check.labels(camera).set(last_check.time_ns / 1e9)
        if last_check.translation_m is not None:
            self.translation.labels(camera).set(last_check.translation_m)
        if last_check.rotation_rad is not None:
            self.rotation.labels(camera).set(last_check.rotation_rad)

    def set_calibrations(self, infos: Iterable[CalibrationInfo]) -> None:
        """Replace ``calwatch_calibration_info`` with the currently active artefacts."""
        self.calibration_info.clear()
        for info in infos:
            self.calibration_info.labels(
                info.kind,
                info.camera,
                info.lens,
                info.part,
                info.version,
                "true" if info.stale else "false",
                "true" if info.provisional else "false",
            ).set(1)
