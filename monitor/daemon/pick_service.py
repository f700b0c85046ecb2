"""The daemon's pick log: one :class:`~monitor.picklog.PickLogger` over the configured cameras.

Built from ``[picklog]`` and the calibration snapshot of each configured camera (the one its
checks loaded, :func:`monitor.check.calibration.load_snapshot`: intrinsics, hand-eye X and grasps,
with their versions). A camera without an active intrinsics or hand-eye version is not logged
(its picks get :class:`PickLogUnavailable`);
the logger starts once one camera has both. Before each pick the service asks the registry
whether the calibration changed (:mod:`monitor.daemon.calibration_follower`: one indexed query)
and reloads it at once when it did, so a pick is logged with the calibration active when it is
logged; :meth:`PickLogService.update` switches the logger (``PickLogger.set_calibrations``: the
next pick starts a new file). Every fiducial
check's frames are logged too, as picks of kind ``fiducial-check``
(:meth:`PickLogService.log_check`): the observed object is the fiducial (``obj`` = ``fid``).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from prometheus_client import CollectorRegistry
from sqlalchemy.exc import SQLAlchemyError

from monitor.check.calibration import CalibrationSnapshot, load_snapshot
from monitor.check.checks import CheckCapture
from monitor.config import CameraConfig, PickLogSettings
from monitor.daemon.calibration_follower import CalibrationFollower
from monitor.picklog.calibration import PickCalibration
from monitor.picklog.encoder import FrameFormat
from monitor.picklog.errors import InvalidPick, PickLogError
from monitor.picklog.logger import LogOutcome, PickLogger
from monitor.picklog.pick_rows import PickIndexEntry, recent_pick_keys
from monitor.picklog.record import Pick, PickOutcome
from monitor.picklog.reindex import reindex_files
from monitor.picklog.writer import Rotation
from registry.artefacts import (
    ArtefactKind,
)
from registry.core.frames import FramedTransform
from registry.settings import RegistrySettings, resolve_data_dir
from registry.store import Registry

__all__ = [
    "CHECK_KIND",
    "PickLogService",
    "PickLogUnavailable",
    "pick_calibration",
    "pick_directory",
]

log = logging.getLogger(__name__)

CHECK_KIND = "fiducial-check"
"""``application["kind"]`` of the picks that carry a fiducial check's frames."""


class PickLogUnavailable(PickLogError, RuntimeError):
    """The pick log cannot take picks now (disabled, or no camera has an active calibration)."""

    def __init__(self, problem: str) -> None:
        self.problem = problem
        super().__init__(f"the pick log is not available: {problem}")


def pick_directory(
    settings: PickLogSettings, registry: RegistrySettings, env: Mapping[str, str]
) -> Path:
    """``[picklog] directory``, else ``<data_dir>/picks`` with data_dir as the registry resolves
    it (:func:`registry.settings.resolve_data_dir`)."""
    if settings.directory is not None:
        return settings.directory.expanduser()
    return resolve_data_dir(registry, env) / "picks"


def pick_calibration(
    snapshot: CalibrationSnapshot, tf_frames: Mapping[str, str] | None = None
) -> PickCalibration | None:
    """The pick log's calibration of the camera of ``snapshot`` (the one loaded for its checks,
    :func:`monitor.check.calibration.load_snapshot`): its active intrinsics and hand-eye with their
    versions and the active grasp offset of every part; ``None`` when intrinsics or hand-eye has
    no active version. An active version imported unmeasured is flagged in ``extra``
    (``unmeasured.<kind>``: the import record), and a provisional (re-anchored, unconfirmed)
    hand-eye as ``provisional.hand-eye`` (why), which every pick file records with the set
    (metadata and ``CameraCalibration``)."""
    s = snapshot
    if (
        s.intrinsics is None
        or s.hand_eye is None
        or s.intrinsics_version is None
        or s.hand_eye_version is None
    ):
        return None
    return PickCalibration(
        camera_serial=s.camera,
        camera=s.intrinsics,
        hand_eye=s.hand_eye,
        versions={
            ArtefactKind.INTRINSICS.value: s.intrinsics_version,
            ArtefactKind.HAND_EYE.value: s.hand_eye_version,
        },
        lens=s.lens,
        grasps=s.grasps,
        extra={
            **{f"unmeasured.{kind}": reason for kind, reason in s.unmeasured.items()},
            **({"provisional.hand-eye": s.provisional} if s.provisional else {}),
        },
        tf_frames=dict(tf_frames or {}),
    )


def _key(cal: PickCalibration) -> tuple[str, tuple[tuple[str, int], ...], tuple[Any, ...]]:
    """What makes a calibration set new (a new file that records it)."""
    grasps = tuple(sorted((g.part, g.gripper or "", g.version) for g in cal.grasps))
    return cal.camera_serial, tuple(sorted(cal.versions.items())), grasps


class PickLogService:
    """The daemon's pick logger and what it logs through; thread-safe.

    ``directory``: the resolved ``[picklog] directory``. ``clock``: int ns UTC.
    ``load_snapshots`` loads the calibration snapshot of every configured camera (raising on
    database errors); the daemon's loads them through its check runners (one cache), the
    default calls :func:`~monitor.check.calibration.load_snapshot` per camera.
    """

    def __init__(
        self,
        settings: PickLogSettings,
        directory: Path,
        cameras: Sequence[CameraConfig],
        registry: Registry,
        metrics_registry: CollectorRegistry,
        *,
        clock: Callable[[], int] = time.time_ns,
        index_sink: Callable[[PickIndexEntry], None] | None = None,
        tf_frames: Mapping[str, str] | None = None,
        removal_sink: Callable[[list[Path], int], None] | None = None,
        tf_cam_frames: Mapping[str, str] | None = None,
        load_snapshots: Callable[[], Sequence[CalibrationSnapshot]] | None = None,
    ) -> None:
        self.settings = settings
        self.tf_frames = dict(tf_frames or {})
        self.tf_cam_frames = dict(tf_cam_frames or {})
        self.directory = directory
        self.cameras = tuple(cameras)
        self.registry = registry
        self.metrics_registry = metrics_registry
        self.clock = clock
        self.index_sink = index_sink
        self.removal_sink = removal_sink
        self.logger: PickLogger | None = None
        self.error: str | None = None
        self._keys: set[tuple[str, tuple[tuple[str, int], ...], tuple[Any, ...]]] = set()
        self._sets: dict[str, PickCalibration] = {}
        self._lock = threading.Lock()
        self._closed = False
        self._load_snapshots = load_snapshots or self._load_each
        self._follower = CalibrationFollower(
            registry, lambda: self.update(self._load_snapshots()), metrics_registry
        )

    def _load_each(self) -> list[CalibrationSnapshot]:
        return [load_snapshot(self.registry, c.serial, c.lens, self.clock()) for c in self.cameras]

    def follow(self, *, force: bool = False, strict: bool = False) -> bool:
        """Reload the calibration if the registry's changed (``force``: in any case) and
        switch the logger to it; ``False`` when the registry could not be asked (the last
        calibration stays). ``strict`` (start-up) raises database errors and a pick log that
        cannot write (the daemon exits 1); otherwise that is logged and reported in health."""
        try:
            return self._follower.follow(force=force, strict=strict)
        except PickLogError as exc:  # e.g. the directory became unwritable: keep serving
            if strict:
                raise
            if self.error != str(exc):  # tried again at every pick: said once
                log.error("pick log not started: %s", exc)
            self.error = str(exc)
            return True

    def _open(self, sets: list[PickCalibration]) -> PickLogger:
        s = self.settings
        logger = PickLogger(
            self.directory,
            sets,
            registry=self.metrics_registry,
            cell=s.cell,
            frame_format=FrameFormat(s.frame_format),
            jpeg_quality=s.jpeg_quality,
            max_queued_frames=s.max_queued_frames,
            max_queued_picks=s.max_queued_picks,
            max_frame_wait_s=s.max_frame_wait_s,
            rotation=Rotation(s.rotation_max_bytes, s.rotation_max_duration_s),
            fsync_interval_s=s.fsync_interval_s,
            retention=s.retention(),
            clock=self.clock,
            index_sink=self.index_sink,
            frame_policy=s.frames(),
            removal_sink=self.removal_sink,
        )
        for r in logger.repaired:
            log.warning("pick log: repaired a file left by an unclean stop: %s", r)
        if self.index_sink is not None:
            self._catch_up(logger)
        return logger

    def _catch_up(self, logger: PickLogger) -> None:
        """After an unclean stop: index the picks of the repaired files (the ones the index
        thread had not written yet), then seed the duplicate check with the index's latest ids
        so a client's retry across the restart is not written twice. A database that is down
        costs neither the log nor the picks (``calwatch review reindex`` catches up later)."""
        engine = self.registry.engine
        try:
            if logger.repaired:
                report = reindex_files(engine, [r.path for r in logger.repaired])
                log.info(
                    "pick log: indexed %d picks of the repaired file(s), %d were indexed already",
                    report.inserted,
                    report.already,
                )
            logger.remember(recent_pick_keys(engine, logger.recent_ids))
        except SQLAlchemyError as exc:
            log.warning(
                "pick log: the pick index could not catch up at start (%s); run calwatch "
                "review reindex once the database is back",
                str(exc).splitlines()[0],
            )

    def update(self, snapshots: Sequence[CalibrationSnapshot]) -> None:
        """Follow the cameras' calibration snapshots (the ones their checks loaded: one loader,
        one cache); start the logger or switch its calibration when they changed. Cameras not
        configured for the log are ignored. Raises PickLogWriteError when the directory cannot
        be written (start-up)."""
        configured = {(c.serial, c.lens) for c in self.cameras}
        sets = []
        for snap in snapshots:
            if (snap.camera, snap.lens) not in configured:
                continue
            names = self.tf_frames
            if snap.camera in self.tf_cam_frames:  # [registry] tf_cam_frames: the camera's TF name
                names = names | {"cam": self.tf_cam_frames[snap.camera]}
            cal = pick_calibration(snap, names)
            if cal is None:
                log.debug("pick log: camera %s has no active intrinsics + hand-eye", snap.camera)
            else:
                sets.append(cal)
        keys = {_key(c) for c in sets}
        with self._lock:
            if self._closed or not sets or keys == self._keys:
                return
            if self.logger is None:
                self.logger = self._open(sets)
                log.info(
                    "pick log: writing to %s for camera(s) %s",
                    self.directory,
                    ", ".join(c.camera_serial for c in sets),
                )
            else:
                self.logger.set_calibrations(sets)
                log.info("pick log: calibration changed; the next pick starts a new file")
            self._keys = keys
            self._sets = {c.camera_serial: c for c in sets}

    def image_size_px(self, camera: str) -> tuple[int, int] | None:
        """(width, height) ``camera`` is calibrated for; ``None`` for a camera not in the log;
        :class:`PickLogUnavailable` while the log is not started."""
        return self._started().image_size_px(camera)

    @property
    def retry_after_s(self) -> int:
        """Seconds a client should wait before retrying a pick the log could not take."""
        return max(1, math.ceil(self._started().retry_interval_s))

    def _started(self) -> PickLogger:
        with self._lock:
            logger = self.logger
        if logger is None:
            raise PickLogUnavailable(
                "no configured camera has an active intrinsics and hand-eye version"
            )
        return logger

    def log(self, pick: Pick, *, follow: bool = True) -> LogOutcome:
        """Enqueue ``pick`` with the calibration active now (returns once enqueued, saying what
        it did; ``follow``: ask the registry first and reload a calibration changed since the
        last pick; ``False`` when the caller just did); InvalidPick / PickLogUnavailable
        otherwise."""
        if follow:
            self.follow()
        return self._started().log(pick)

    def log_check(self, capture: CheckCapture) -> None:
        """Log a check's frames, one pick per frame (``CheckRunner.frame_sink``).

        ``T_cam_obj`` is the fiducial as measured by the check (``pose_source: measured``), else
        the commissioned reference (``reference``: a failed check); without either, or for a
        camera not in the pick log, the frames are not logged."""
        self.follow()
        with self._lock:
            logger, cal = self.logger, self._sets.get(capture.camera)
        if logger is None or cal is None:
            return
        result = capture.result
        snap = capture.snapshot
        T_base_fid, source = None, None
        if result.measurement is not None and result.measurement.T.parent == "base":
            T_base_fid, source = result.measurement.T, "measured"
        elif snap is not None and snap.reference is not None:
            T_base_fid, source = snap.reference.T, "reference"
        pose = capture.T_base_flange
        if T_base_fid is None or (cal.hand_eye.parent == "flange" and pose is None):
            log.debug("camera %s: check frames not logged (no fiducial pose)", capture.camera)
            return
        T_cam_fid = cal.T_base_cam(pose).inverse() @ T_base_fid
        T_cam_obj = FramedTransform("cam", "obj", T_cam_fid.matrix)
        rec = result.record
        outcome = result.outcome
        app: dict[str, Any] = {
            "kind": CHECK_KIND,
            "object_frame": "fid",
            "pose_source": source,
            "check_id": rec.id,
            "trigger": rec.trigger.value,
            "verdict": outcome.verdict.value,
            "reason": None if outcome.reason is None else outcome.reason.value,
            "frames": len(capture.images),
        }
        rms = float("nan") if outcome.rms_px is None else float(outcome.rms_px)
        for i, image in enumerate(capture.images):
            try:
                logger.log(
                    Pick(
                        pick_id=f"check-{capture.camera}-{rec.started_ns}-{i}",
                        time_ns=rec.started_ns + i,
                        camera_serial=capture.camera,
                        T_cam_obj=T_cam_obj,
                        frame=image,
                        reprojection_rms_px=rms,
                        outcome=PickOutcome.UNKNOWN,
                        T_base_flange=pose,
                        application={**app, "frame_index": i},
                    )
                )
            except InvalidPick as exc:  # e.g. a frame not of the calibrated size: the check
                # itself is stored and counted; only its frame is not logged
                log.warning("camera %s: check frame %d not logged: %s", capture.camera, i, exc)

    def health(self) -> dict[str, Any]:
        """``/healthz``'s ``pick_log``; ``ok`` is false while the log cannot write (the daemon
        then reports ``degraded``)."""
        with self._lock:
            logger = self.logger
            cameras = sorted(self._sets)
        if logger is None:
            return {
                "enabled": True,
                "ok": self.error is None,  # not started for want of a calibration is no fault
                "writing": False,
                "directory": str(self.directory),
                "cameras": [],
                "problem": self.error
                or "no configured camera has an active intrinsics and hand-eye version",
            }
        err = logger.last_error
        writable = self.metrics_registry.get_sample_value("calwatch_pick_log_writable") == 1
        return {
            "enabled": True,
            "ok": writable,
            "writing": writable,
            "directory": str(self.directory),
            "cameras": cameras,
            "queue_depth": logger.queue_depth,
            "problem": None if writable or err is None else str(err),
        }

    def close(self) -> None:
        """Drain the queue and finish the open file (SIGTERM). Idempotent."""
        with self._lock:
            self._closed = True
            logger, self.logger = self.logger, None
        if logger is not None:
            logger.close()
            log.info("pick log: drained and finished in %s", self.directory)
