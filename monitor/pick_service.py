"""The daemon's pick log: one :class:`~monitor.picklog.PickLogger` over the configured cameras.

Built from ``[picklog]`` and the active calibration set of each configured camera (intrinsics
K/distortion/size and hand-eye X from the registry, with their versions). A camera without an
active intrinsics or hand-eye version is not logged (its picks get :class:`PickLogUnavailable`);
the logger starts once one camera has both. :meth:`PickLogService.refresh` follows activations
and rollbacks (``PickLogger.set_calibrations``: the next pick starts a new file). Every fiducial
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

import numpy as np
from prometheus_client import CollectorRegistry
from sqlalchemy.exc import SQLAlchemyError

from monitor.checks import CheckCapture
from monitor.config import CameraConfig, PickLogSettings
from monitor.picklog.calibration import CalibrationSet, GraspOffset, RosDistortionModel
from monitor.picklog.encoder import FrameFormat
from monitor.picklog.errors import InvalidPick, PickLogError
from monitor.picklog.logger import LogOutcome, PickLogger
from monitor.picklog.pick_rows import PickIndexEntry, recent_pick_keys
from monitor.picklog.record import Pick, PickOutcome
from monitor.picklog.reindex import reindex_files
from monitor.picklog.writer import Rotation
from registry.artefacts import (
    ArtefactKind,
    GraspPayload,
    HandEyePayload,
    IntrinsicsPayload,
    StreamKey,
)
from registry.core.distortion import DistortionModel
from registry.core.frames import FramedTransform
from registry.settings import RegistrySettings, resolve_data_dir
from registry.store import Registry

__all__ = [
    "CHECK_KIND",
    "PickLogService",
    "PickLogUnavailable",
    "calibration_set",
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


def _model(m: DistortionModel) -> RosDistortionModel:
    if m is DistortionModel.FISHEYE:
        return RosDistortionModel.FISHEYE
    if m is DistortionModel.RADTAN5:
        return RosDistortionModel.PLUMB_BOB
    return RosDistortionModel.RATIONAL_POLYNOMIAL


def calibration_set(
    registry: Registry, serial: str, lens: str, tf_frames: Mapping[str, str] | None = None
) -> CalibrationSet | None:
    """The active intrinsics and hand-eye of ``serial`` + ``lens`` as the pick log's set, with
    the active grasp offset of every part (and gripper) registered for them, or ``None`` when
    intrinsics or hand-eye has no active version (raises on database errors). An active version
    imported unmeasured is flagged in ``extra`` (``unmeasured.<kind>``: the import record), which
    every pick file records with the set."""
    found = {}
    for kind in (ArtefactKind.INTRINSICS, ArtefactKind.HAND_EYE):
        v = registry.active(StreamKey(kind=kind, camera=serial, lens=lens), missing_ok=True)
        if v is None:
            return None
        found[kind] = v
    vi, vh = found[ArtefactKind.INTRINSICS], found[ArtefactKind.HAND_EYE]
    pi, ph = vi.artefact.payload, vh.artefact.payload
    assert isinstance(pi, IntrinsicsPayload) and isinstance(ph, HandEyePayload)
    return CalibrationSet(
        camera_serial=serial,
        K=pi.K_array,
        distortion=np.array(pi.distortion, dtype=np.float64),
        image_size_px=(pi.image_width_px, pi.image_height_px),
        hand_eye=ph.transform,
        versions={
            ArtefactKind.INTRINSICS.value: vi.version,
            ArtefactKind.HAND_EYE.value: vh.version,
        },
        model=_model(pi.distortion_model),
        lens=lens,
        grasps=_grasps(registry, serial, lens),
        extra={
            f"unmeasured.{kind.value}": reason
            for kind, v in found.items()
            if (reason := registry.unmeasured_reason(v))
        },
        tf_frames=dict(tf_frames or {}),
    )


def _grasps(registry: Registry, serial: str, lens: str) -> tuple[GraspOffset, ...]:
    out = []
    for key in registry.streams(camera=serial, kind=ArtefactKind.GRASP):
        if key.lens != lens or key.part is None:
            continue
        v = registry.active(key)
        if v is None:
            continue
        payload = v.artefact.payload
        assert isinstance(payload, GraspPayload)
        out.append(GraspOffset(key.part, payload.transform, v.version, key.gripper))
    return tuple(out)


def _key(cal: CalibrationSet) -> tuple[str, tuple[tuple[str, int], ...], tuple[Any, ...]]:
    """What makes a calibration set new (a new file that records it)."""
    grasps = tuple(sorted((g.part, g.gripper or "", g.version) for g in cal.grasps))
    return cal.camera_serial, tuple(sorted(cal.versions.items())), grasps


class PickLogService:
    """The daemon's pick logger and what it logs through; thread-safe.

    ``directory``: the resolved ``[picklog] directory``. ``clock``: int ns UTC.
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
        self._sets: dict[str, CalibrationSet] = {}
        self._lock = threading.Lock()
        self._closed = False

    def _open(self, sets: list[CalibrationSet]) -> PickLogger:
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

    def refresh(self) -> None:
        """Reload the calibration sets; start the logger or switch its calibration when they
        changed. Raises PickLogWriteError when the directory cannot be written (start-up) and
        database errors (callers keep the sets they had)."""
        sets = []
        for c in self.cameras:
            names = self.tf_frames
            if c.serial in self.tf_cam_frames:  # [registry] tf_cam_frames: the camera's TF name
                names = names | {"cam": self.tf_cam_frames[c.serial]}
            cal = calibration_set(self.registry, c.serial, c.lens, names)
            if cal is None:
                log.debug("pick log: camera %s has no active intrinsics + hand-eye", c.serial)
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

    def log(self, pick: Pick) -> LogOutcome:
        """Enqueue ``pick`` (returns at once, saying what it did); InvalidPick /
        PickLogUnavailable otherwise."""
        return self._started().log(pick)

    def log_check(self, capture: CheckCapture) -> None:
        """Log a check's frames, one pick per frame (``CheckRunner.frame_sink``).

        ``T_cam_obj`` is the fiducial as measured by the check (``pose_source: measured``), else
        the commissioned reference (``reference``: a failed check); without either, or for a
        camera not in the pick log, the frames are not logged."""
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
