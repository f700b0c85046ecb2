"""``PickLogger``: the in-process API that vision apps (and the daemon's HTTP ingest) log through.

``log(pick)`` validates, computes the base-frame poses through the camera's calibration set and
enqueues; it never waits for encoding or disk. One writer thread
(:mod:`monitor.picklog.writer_thread`) drains the queue in order, hands frames to the encoder
pool a few picks ahead, and writes each pick as one chunk into files that
:mod:`monitor.picklog.writer` rotates and finishes. Overload drops
the *frame* of new picks first (metadata is kept) once ``max_queued_frames`` are pending, writes a
pick without its frame when the frame is not encoded ``max_frame_wait_s`` after ``log()`` (so
metadata reaches the file, and the fsync, within a bounded time), and drops whole picks only when
``max_queued_picks`` records wait; every drop is counted. Write errors (disk full,
unwritable directory) are logged, counted and exported, the pick is dropped, and from then on
``log()`` refuses picks (:attr:`LogOutcome.NOT_WRITABLE`: retry later) until the writer thread,
trying a new file every ``retry_interval_s``, writes again: the pick cycle never hangs on the log,
and no pick is acknowledged while the log cannot write it. A pick its file cannot hold (a value
the MCAP encoder refuses) is dropped and counted alone; the next pick goes into a new file.

``log()`` says what it did (:class:`LogOutcome`): queued, queued without its frame, dropped (the
queue is full: a caller that can retry should), not writable (the log cannot write now: retry
later), or refused as a duplicate — a pick id this
camera logged already among the last ``recent_ids`` picks (a client retrying a pick that did
arrive), so that a retry never writes a pick twice. A pick lost to a write error leaves the
recent ids, so its retry is written.
"""

from __future__ import annotations

import dataclasses
import logging
import shutil
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from prometheus_client import CollectorRegistry

from monitor.picklog.budget import RetentionRunner
from monitor.picklog.calibration import PickCalibration
from monitor.picklog.encoder import EncoderKind, FrameFormat
from monitor.picklog.errors import InvalidPick, PickLogClosed, PickLogWriteError
from monitor.picklog.frame_policy import FrameChoice, FramePolicy, FrameSampler
from monitor.picklog.lock import DirectoryLock
from monitor.picklog.messages import ResolvedPick, resolve_pick
from monitor.picklog.metrics import DropReason, PickLogMetrics
from monitor.picklog.outcome import LogOutcome
from monitor.picklog.pick_queue import PickQueue, QueuedPick
from monitor.picklog.pick_rows import PickIndexEntry
from monitor.picklog.pickfile import FileHeader, software_versions
from monitor.picklog.record import Pick
from monitor.picklog.repair import repair_leftovers
from monitor.picklog.retention import DiskUsage, Retention
from monitor.picklog.writer import PickLogWriter, Rotation
from monitor.picklog.writer_thread import WriterThread
from registry.errors import InvalidInput

__all__ = ["LogOutcome", "PickIndexEntry", "PickLogger"]

log = logging.getLogger(__name__)

_NO_FRAME = FrameChoice(False)


class PickLogger:
    """Log picks to MCAP files in ``directory``; a context manager that drains and finishes.

    ``calibrations``: one :class:`PickCalibration` per camera (by serial). ``registry``: the
    Prometheus registry to export metrics on. ``clock``: ns since the Unix epoch. ``index_sink``
    receives a :class:`PickIndexEntry` for each written pick (from the writer thread).
    Raises :class:`PickLogWriteError` at once when ``directory`` cannot be written or another
    logger writes there (one writer per directory: an advisory lock).

    Durability: a pick reaches the file (the page cache: safe against a process crash) within
    ``max_frame_wait_s`` of ``log()`` unless the writer is overloaded beyond its queue, and the
    disk (safe against power loss) within a further ``fsync_interval_s``. Keep
    ``max_frame_wait_s`` below ``fsync_interval_s`` so that every pick logged more than one fsync
    interval before a crash is complete after repair; ``None`` waits for every frame.

    ``frame_policy``: which picks keep their frame and how a kept success is stored
    (:mod:`monitor.picklog.frame_policy`; default: every frame, as given). A frame the policy
    does not keep is counted as skipped (``calwatch_pick_frames_skipped``), never as dropped.

    ``retention`` runs at start and after each rotation (and while the disk cannot be written);
    ``removal_sink(paths, time_ns)`` hears of the files it deleted (the index marks their rows).
    The budget, the bytes used and how long the budget holds at the current rate are exported;
    a budget that cannot hold ``retention.max_age_s`` is logged at start as a warning.
    """

    def __init__(
        self,
        directory: str | Path,
        calibrations: Iterable[PickCalibration],
        *,
        registry: CollectorRegistry,
        cell: str = "cell",
        frame_format: FrameFormat = FrameFormat.PNG,
        encoder_kind: EncoderKind = EncoderKind.THREAD,
        encoder_workers: int | None = None,
        jpeg_quality: int = 95,
        max_queued_frames: int = 8,
        max_queued_picks: int = 4096,
        max_frame_wait_s: float | None = 0.4,
        rotation: Rotation | None = None,
        fsync_interval_s: float = 0.5,
        retry_interval_s: float = 1.0,
        retention: Retention | None = None,
        prefix: str = "picks",
        clock: Callable[[], int] = time.time_ns,
        index_sink: Callable[[PickIndexEntry], None] | None = None,
        recent_ids: int = 65536,
        max_clock_ahead_s: float = 86400.0,
        frame_policy: FramePolicy | None = None,
        removal_sink: Callable[[list[Path], int], None] | None = None,
        disk_usage: Callable[[Path], DiskUsage] = shutil.disk_usage,
    ) -> None:
        self.directory = Path(directory)
        self.metrics = PickLogMetrics(registry)
        self._sampler = FrameSampler(frame_policy or FramePolicy())
        self._cals = self._check_cals(calibrations)
        self.metrics.add_cameras(self._cals)
        self._clock = clock
        self._max_frames = max_queued_frames
        self._max_picks = max_queued_picks
        self._max_ahead_ns = int(max_clock_ahead_s * 1e9)
        retention_runner = (
            None
            if retention is None
            else RetentionRunner(
                self.directory, retention, self.metrics, clock, removal_sink, disk_usage
            )
        )
        self._check_directory()
        self._lock = DirectoryLock(self.directory)
        try:
            self.repaired = repair_leftovers(self.directory)
        except BaseException:
            self._lock.release()
            raise
        self._cell = cell
        self._software = software_versions()
        writer = PickLogWriter(
            self.directory,
            FileHeader(cell, dict(self._cals), self._software),
            prefix=prefix,
            rotation=rotation,
            fsync_interval_s=fsync_interval_s,
            clock=clock,
        )
        self._queue = PickQueue(recent_ids)
        try:
            self._writer_thread = WriterThread(
                self._queue,
                writer,
                (frame_format, encoder_kind, encoder_workers, jpeg_quality),
                self.metrics,
                clock=clock,
                max_frame_wait_s=max_frame_wait_s,
                fsync_interval_s=fsync_interval_s,
                retry_interval_s=retry_interval_s,
                retention=retention_runner,
                index_sink=index_sink,
            )
        except BaseException:
            writer.close()
            self._lock.release()
            raise
        self._closed = False
        self._writer_thread.apply_retention()
        self._writer_thread.start()

    @staticmethod
    def _check_cals(calibrations: Iterable[PickCalibration]) -> dict[str, PickCalibration]:
        cals: dict[str, PickCalibration] = {}
        for cal in calibrations:
            if cal.camera_serial in cals:
                raise InvalidInput(f"two calibration sets for camera {cal.camera_serial!r}")
            cals[cal.camera_serial] = cal
        if not cals:
            raise InvalidInput("the pick logger needs the calibration set of at least one camera")
        return cals

    def _check_directory(self) -> None:
        d = self.directory
        try:
            d.mkdir(parents=True, exist_ok=True)
            probe = d / f".picklog-probe-{threading.get_ident()}"
            probe.write_bytes(b"")
            probe.unlink()
        except OSError as exc:
            self.metrics.write_errors.inc()
            self.metrics.writable.set(0)
            raise PickLogWriteError(str(d), exc.strerror or str(exc)) from exc

    # -- the caller's side ------------------------------------------------------------------

    def log(self, pick: Pick) -> LogOutcome:
        """Enqueue ``pick``; returns at once, saying what it did. Raises :class:`InvalidPick` for a
        pick that can never be logged (unknown camera, a frame not of the camera's calibrated
        size, a capture time more than ``max_clock_ahead_s`` ahead of the clock, eye-in-hand
        without ``T_base_flange``) and :class:`PickLogClosed` after :meth:`close`."""
        ahead_ns = pick.time_ns - self._clock()
        if ahead_ns > self._max_ahead_ns:
            raise InvalidPick(
                pick.pick_id,
                f"time_ns {pick.time_ns} is {ahead_ns / 1e9:.0f} s ahead of this host's clock "
                f"(at most {self._max_ahead_ns / 1e9:.0f} s): check the sender's clock",
            )
        while True:
            cal = self._cals.get(pick.camera_serial)
            if cal is None:
                raise InvalidPick(
                    pick.pick_id,
                    f"no calibration set for camera {pick.camera_serial!r} "
                    f"(known: {', '.join(sorted(self._cals))})",
                )
            if pick.frame is not None and pick.frame.shape[1::-1] != cal.image_size_px:
                h, w = pick.frame.shape[:2]
                cw, ch = cal.image_size_px
                raise InvalidPick(
                    pick.pick_id,
                    f"frame is {w}x{h} px, camera {pick.camera_serial!r} is calibrated for "
                    f"{cw}x{ch} px",
                )
            resolved = resolve_pick(pick, cal)
            with self._queue.cond:
                if self._cals.get(pick.camera_serial) is cal:  # no calibration change meanwhile
                    return self._enqueue(resolved)

    def remember(self, keys: Iterable[tuple[str, str]]) -> None:
        """Treat these (camera, pick id) as logged (oldest first): a daemon restarting seeds
        them from the pick index, so a client's retry across the restart is a duplicate."""
        with self._queue.cond:
            self._queue.remember(keys)

    def image_size_px(self, camera_serial: str) -> tuple[int, int] | None:
        """(width, height) the camera is calibrated for, or ``None`` for an unknown camera."""
        cal = self._cals.get(camera_serial)
        return None if cal is None else cal.image_size_px

    @property
    def retry_interval_s(self) -> float:
        """How often the writer tries again after a write error (a client's Retry-After)."""
        return self._writer_thread.retry_ns / 1e9

    @property
    def recent_ids(self) -> int:
        """How many (camera, pick id) the duplicate check remembers."""
        return self._queue.recent_max

    def _enqueue(self, resolved: ResolvedPick) -> LogOutcome:
        """Append to the queue (its cond held) or drop and count."""
        q = self._queue
        pick = resolved.pick
        serial = pick.camera_serial
        if q.closing:
            raise PickLogClosed()
        key = (serial, pick.pick_id)
        if key in q.recent:
            self.metrics.picks_duplicate.labels(serial).inc()
            return LogOutcome.DUPLICATE
        if q.unwritable:
            self.metrics.picks_dropped.labels(serial, DropReason.WRITE_ERROR).inc()
            if pick.frame is not None:
                self.metrics.frames_dropped.labels(serial, DropReason.WRITE_ERROR).inc()
            return LogOutcome.NOT_WRITABLE
        if len(q.items) >= self._max_picks:
            self.metrics.picks_dropped.labels(serial, DropReason.OVERLOAD).inc()
            if pick.frame is not None:
                self.metrics.frames_dropped.labels(serial, DropReason.OVERLOAD).inc()
            return LogOutcome.DROPPED
        q.remember([key])
        choice = _NO_FRAME
        skipped = False
        if pick.frame is not None:
            choice = self._sampler.choose(serial, pick.outcome, pick.application)
            if not choice.keep:
                skipped = True
                self.metrics.frames_skipped.labels(serial).inc()
                resolved = dataclasses.replace(resolved, pick=dataclasses.replace(pick, frame=None))
                pick = resolved.pick
        drop = pick.frame is not None and q.frames_pending >= self._max_frames
        if drop:
            self.metrics.frames_dropped.labels(serial, DropReason.OVERLOAD).inc()
            # keep no reference: a queue of dropped 5 MP frames would hold gigabytes
            resolved = dataclasses.replace(resolved, pick=dataclasses.replace(pick, frame=None))
        elif pick.frame is not None:
            q.frames_pending += 1
        q.items.append(QueuedPick(resolved, drop, time.monotonic(), choice, skipped))
        self.metrics.queue_depth.set(len(q.items))
        q.cond.notify()
        return LogOutcome.FRAME_DROPPED if drop else LogOutcome.QUEUED

    def set_calibrations(self, calibrations: Iterable[PickCalibration]) -> None:
        """A calibration changed (activation, rollback): picks logged from now on use it, and the
        next pick starts a new file whose header records it."""
        cals = self._check_cals(calibrations)
        self.metrics.add_cameras(cals)
        with self._queue.cond:
            self._cals = cals
            self._queue.items.append(FileHeader(self._cell, dict(cals), self._software))
            self._queue.cond.notify()

    @property
    def queue_depth(self) -> int:
        with self._queue.cond:
            return len(self._queue.items)

    @property
    def last_error(self) -> PickLogWriteError | None:
        """The last write error (``None`` before the first one)."""
        return self._writer_thread.last_error

    def close(self) -> None:
        """Drain the queue, finish the open file and stop. Idempotent."""
        with self._queue.cond:
            if self._closed:
                return
            self._queue.closing = True
            self._queue.cond.notify_all()
        try:
            self._writer_thread.stop()
        finally:
            self._lock.release()
        self._closed = True

    def __enter__(self) -> PickLogger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
