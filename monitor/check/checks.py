"""One fiducial check of one camera: grab, look up the calibration, verdict, store, export.

:class:`CheckRunner` is what the CLI, the scheduler and the HTTP API call. It never raises out
of :meth:`CheckRunner.run` for what happens during a check: a missing camera, a fault in the
frames or a database that cannot be reached each become a verdict, a metric and one log line,
and so does a defect in the check itself (``failed`` with reason ``internal-error``, stored and
counted like any other failure, its traceback logged); frames that repeat one another exactly
are ``failed`` with reason ``frozen-frames`` (:mod:`monitor.check.frozen_frames`). Only a frame
count outside ``MIN_FRAMES_PER_CHECK..MAX_FRAMES_PER_CHECK`` (a caller's mistake, validated
by the config, the CLI and the API before) raises :class:`InvalidInput`. While the database is
unreachable the runner keeps checking with the calibration it last loaded
(:attr:`CheckRunner.db_fault` says so).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from monitor.check.calibration import CalibrationSnapshot, load_snapshot
from monitor.check.capture import CameraHandle, check_pose
from monitor.check.frozen_frames import FrozenFrames, refuse_frozen
from monitor.check.metrics import MonitorMetrics
from monitor.check.sources import CameraUnavailable
from monitor.check.store import DB_ERRORS, CheckRecord, Trigger, insert_check
from monitor.config import CameraConfig
from registry.core.drift import (
    MAX_FRAMES_PER_CHECK,
    MIN_FRAMES_PER_CHECK,
    CheckOutcome,
    FailureReason,
    Verdict,
    failed_check,
)
from registry.core.fiducial_check import check_fiducial
from registry.core.fiducial_measurement import FiducialMeasurement
from registry.core.frames import FramedTransform
from registry.errors import CalwatchError, InvalidInput
from registry.store import Registry

__all__ = [
    "CheckCapture",
    "CheckResult",
    "CheckRunner",
    "TornFrames",
    "check_frame_count",
    "record_from",
    "torn_rows",
]

log = logging.getLogger(__name__)


TORN_TAIL_FRACTION = 0.05
"""A frame whose last rows (at least this fraction of its height) are all exactly 0 is torn."""


class TornFrames(InvalidInput):
    """Most frames of a check arrived incomplete (a zeroed tail: a torn frame buffer)."""

    def __init__(self, torn: int, frames: int) -> None:
        self.torn = torn
        self.frames = frames
        super().__init__(
            f"{torn} of {frames} frames are torn (rows at the bottom all zero): expected a "
            "majority of complete frames (cable, bandwidth or driver fault?)"
        )


def torn_rows(image: NDArray[np.uint8]) -> int:
    """Rows at the bottom of a grey frame that are entirely 0 when they make a torn tail
    (>= ``TORN_TAIL_FRACTION`` of the height; a sensor with read noise never gives those),
    else 0."""
    if image.ndim != 2 or image.size == 0:
        return 0
    row_max = image.max(axis=1)
    nonzero = np.flatnonzero(row_max)
    tail = image.shape[0] - (int(nonzero[-1]) + 1 if nonzero.size else 0)
    return tail if tail >= TORN_TAIL_FRACTION * image.shape[0] else 0


@dataclass(frozen=True)
class CheckResult:
    """A finished check: the stored record (``record.id`` None when it could not be stored)."""

    record: CheckRecord
    outcome: CheckOutcome
    measurement: FiducialMeasurement | None = None


@dataclass(frozen=True)
class CheckCapture:
    """What a finished check saw, for the pick log: the grabbed frames ((H, W) uint8 grey, in
    grab order), the calibration it went through, the robot pose used (eye-in-hand) and the
    result."""

    camera: str
    images: tuple[NDArray[np.uint8], ...]
    snapshot: CalibrationSnapshot | None
    T_base_flange: FramedTransform | None
    result: CheckResult


def record_from(
    cfg: CameraConfig,
    snap: CalibrationSnapshot | None,
    outcome: CheckOutcome,
    measured: FiducialMeasurement | None,
    *,
    trigger: Trigger,
    shift_ns: int | None,
    started_ns: int,
    finished_ns: int,
    frames_requested: int,
) -> CheckRecord:
    """The ``checks`` row of one outcome."""
    d = outcome.drift
    fl = outcome.floor
    th = cfg.thresholds()
    detail: dict[str, object] = {
        "message": outcome.detail,
        "frames_requested": frames_requested,
        "thresholds": {
            "warn_mm": th.warn_mm,
            "alarm_mm": th.alarm_mm,
            "warn_deg": th.warn_deg,
            "alarm_deg": th.alarm_deg,
        },
    }
    if measured is not None:
        detail["T_base_fid"] = measured.T.to_dict()
    if d is not None:
        detail["drift_translation_m"] = [float(x) for x in d.translation_m]
        detail["drift_rotation_rad"] = [float(x) for x in d.rotation_rad]
    if fl is not None:
        detail["floor_translation_worst_mm"] = 1000.0 * fl.translation_worst_m
        detail["floor_rotation_worst_deg"] = math.degrees(fl.rotation_worst_rad)
    return CheckRecord(
        camera=cfg.serial,
        lens=cfg.lens,
        trigger=trigger,
        started_ns=started_ns,
        finished_ns=finished_ns,
        verdict=outcome.verdict,
        reason=outcome.reason,
        shift_ns=shift_ns,
        translation_drift_m=None if d is None else float(d.translation_norm_m),
        rotation_drift_rad=None if d is None else float(d.rotation_angle_rad),
        noise_translation_m=None if fl is None else float(fl.translation_sigma_m),
        noise_rotation_rad=None if fl is None else float(fl.rotation_sigma_rad),
        frames_used=0 if measured is None else int(measured.n_frames),
        reprojection_rms_px=None if outcome.rms_px is None else float(outcome.rms_px),
        intrinsics_version=None if snap is None else snap.intrinsics_version,
        hand_eye_version=None if snap is None else snap.hand_eye_version,
        reference_version=None if snap is None else snap.reference_version,
        detail=detail,
    )


@dataclass
class CheckRunner:
    """Runs checks of one camera. ``clock``: int ns UTC; ``metrics`` optional (CLI runs)."""

    cfg: CameraConfig
    camera: CameraHandle
    registry: Registry
    clock: Callable[[], int] = time.time_ns
    metrics: MonitorMetrics | None = None
    snapshot: CalibrationSnapshot | None = None
    db_fault: str | None = None
    frame_sink: Callable[[CheckCapture], None] | None = None
    """Receives every finished check's frames (the daemon's pick log); must not raise."""
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def load(self) -> CalibrationSnapshot:
        """Reload the active calibration and keep it; raises on database errors (the last one
        loaded stays)."""
        snap = load_snapshot(self.registry, self.cfg.serial, self.cfg.lens, self.clock())
        self.snapshot = snap
        self.db_fault = None
        return snap

    def refresh(self) -> CalibrationSnapshot | None:
        """Reload the active calibration; on a database error keep the last one loaded."""
        try:
            self.load()
        except DB_ERRORS as exc:
            self.db_fault = f"database unreachable: {type(exc).__name__}"
            log.warning(
                "camera %s: %s; checking with the calibration loaded before",
                self.cfg.serial,
                self.db_fault,
            )
        return self.snapshot

    def _robot_pose(self, T_request: FramedTransform | None) -> FramedTransform | None:
        if T_request is not None:
            return T_request
        return check_pose(self.cfg, self.camera)

    def run(
        self,
        trigger: Trigger,
        *,
        shift_ns: int | None = None,
        frames: int | None = None,
        T_base_flange: FramedTransform | None = None,
    ) -> CheckResult:
        """One check now; stores it (unless the database is down) and exports the metrics.

        ``frames``: frames to grab (default ``frames_per_check``); outside
        ``MIN_FRAMES_PER_CHECK..MAX_FRAMES_PER_CHECK`` raises :class:`InvalidInput`."""
        n = self.cfg.frames_per_check if frames is None else frames
        check_frame_count(n)
        with self._lock:  # one check of a camera at a time (scheduler, API and catch-up)
            return self._run(trigger, shift_ns, n, T_base_flange)

    def _run(
        self,
        trigger: Trigger,
        shift_ns: int | None,
        n: int,
        T_request: FramedTransform | None,
    ) -> CheckResult:
        t0 = time.perf_counter()
        started = int(self.clock())
        snap = self.snapshot
        measured: FiducialMeasurement | None = None
        grabbed: list[NDArray[np.uint8]] = []
        pose: FramedTransform | None = None
        try:
            snap = self.refresh()
            grabbed = [self.camera.frames.grab().image for _ in range(n)]
            images = [im for im in grabbed if torn_rows(im) == 0]
            if 2 * len(images) <= len(grabbed):
                raise TornFrames(len(grabbed) - len(images), len(grabbed))
            refuse_frozen(images)  # a repeated frame would shrink the noise estimate
            he = None if snap is None else snap.hand_eye
            pose = self._robot_pose(T_request) if he is not None and he.parent == "flange" else None
            outcome, measured = check_fiducial(
                images,
                self.cfg.fiducial_kind(),
                None if snap is None else snap.intrinsics,
                he,
                None if snap is None else snap.reference,
                None if snap is None else snap.reference_set,
                None if snap is None else snap.active_set,
                self.cfg.thresholds(),
                pose,
            )
        except CameraUnavailable as exc:
            outcome = failed_check(FailureReason.CAMERA_UNAVAILABLE, str(exc))
        except TornFrames as exc:
            outcome = failed_check(FailureReason.CORRUPTED_FRAME, str(exc))
        except FrozenFrames as exc:
            outcome = failed_check(FailureReason.FROZEN_FRAMES, str(exc))
        except CalwatchError as exc:  # a robot pose source or config fault: still a verdict
            outcome = failed_check(FailureReason.POSE_NOT_FOUND, str(exc))
        except Exception as exc:  # a defect in the check: a failed check all the same, never lost
            log.exception("camera %s: the check crashed", self.cfg.serial)
            measured = None
            outcome = failed_check(
                FailureReason.INTERNAL_ERROR, f"the check crashed: {type(exc).__name__}: {exc}"
            )
        finished = int(self.clock())
        record = record_from(
            self.cfg,
            snap,
            outcome,
            measured,
            trigger=trigger,
            shift_ns=shift_ns,
            started_ns=started,
            finished_ns=finished,
            frames_requested=n,
        )
        try:
            record = _with_id(record, insert_check(self.registry.engine, record))
        except DB_ERRORS as exc:
            self.db_fault = f"database unreachable: {type(exc).__name__}"
            log.warning("camera %s: check not stored: %s", self.cfg.serial, exc)
        except Exception:  # a defect in storing: the verdict is still counted and returned
            log.exception("camera %s: check not stored", self.cfg.serial)
        duration = time.perf_counter() - t0
        if self.metrics is not None:
            self.metrics.observe_check(self.cfg.serial, outcome, finished, duration)
        _log_line(self.cfg.serial, trigger, outcome, duration)
        result = CheckResult(record, outcome, measured)
        if self.frame_sink is not None and grabbed:
            capture = CheckCapture(self.cfg.serial, tuple(grabbed), snap, pose, result)
            try:
                self.frame_sink(capture)
            except Exception:  # the check is stored; its frames are a by-product
                log.exception("camera %s: check frames not logged", self.cfg.serial)
        return result


def check_frame_count(n: int, what: str = "frames per check") -> None:
    """Raise :class:`InvalidInput` (naming ``what``) unless ``n`` frames per check is in the
    allowed range."""
    if isinstance(n, bool) or not MIN_FRAMES_PER_CHECK <= n <= MAX_FRAMES_PER_CHECK:
        raise InvalidInput(
            f"{what} {n!r}: expected an integer from {MIN_FRAMES_PER_CHECK} to "
            f"{MAX_FRAMES_PER_CHECK} (one frame cannot estimate its own noise)"
        )


def _with_id(record: CheckRecord, row_id: int) -> CheckRecord:
    return replace(record, id=row_id)


def _log_line(camera: str, trigger: Trigger, outcome: CheckOutcome, duration_s: float) -> None:
    level = logging.WARNING if outcome.verdict in (Verdict.ALARM, Verdict.FAILED) else logging.INFO
    d = outcome.drift
    drift = "" if d is None else f" drift {d.translation_mm:.3f} mm {d.rotation_deg:.4f} deg"
    reason = "" if outcome.reason is None else f" ({outcome.reason.value})"
    log.log(
        level,
        "check camera=%s trigger=%s verdict=%s%s%s in %.2f s: %s",
        camera,
        trigger.value,
        outcome.verdict.value,
        reason,
        drift,
        duration_s,
        outcome.detail,
    )
