"""``PickLogger``: the in-process API that vision apps (and the daemon's HTTP ingest) log through.

``log(pick)`` validates, computes the base-frame poses through the camera's calibration set and
enqueues; it never waits for encoding or disk. One writer thread drains the queue in order, hands
frames to the encoder pool a few picks ahead, and writes each pick as one chunk. Overload drops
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
import math
import shutil
import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable, Iterable
from concurrent.futures import BrokenExecutor, Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
from numpy.typing import NDArray
from prometheus_client import CollectorRegistry

from monitor.picklog.budget import RetentionRunner
from monitor.picklog.calibration import CalibrationSet
from monitor.picklog.encoder import EncodedFrame, EncoderKind, FrameEncoder, FrameFormat
from monitor.picklog.errors import InvalidPick, PickLogClosed, PickLogWriteError, PickNotWritten
from monitor.picklog.frame_policy import FrameChoice, FramePolicy, FrameSampler
from monitor.picklog.lock import DirectoryLock
from monitor.picklog.messages import ResolvedPick, pick_messages, resolve_pick
from monitor.picklog.metrics import DropReason, PickLogMetrics
from monitor.picklog.outcome import LogOutcome
from monitor.picklog.pick_rows import PickIndexEntry
from monitor.picklog.pickfile import FileHeader, software_versions
from monitor.picklog.record import Pick
from monitor.picklog.repair import repair_leftovers
from monitor.picklog.retention import DiskUsage, Retention
from monitor.picklog.writer import PickLogWriter, Rotation
from registry.errors import InvalidInput

__all__ = ["LogOutcome", "PickIndexEntry", "PickLogger"]

log = logging.getLogger(__name__)

_NO_FRAME = FrameChoice(False)


@dataclass
class _Item:
    resolved: ResolvedPick
    frame_dropped: bool
    enqueued_s: float  # time.monotonic() at log()
    choice: FrameChoice  # the frame policy's answer (how a kept frame is encoded)
    frame_skipped: bool = False  # not kept by the frame policy (not a drop)

    @property
    def pick(self) -> Pick:
        return self.resolved.pick


class PickLogger:
    """Log picks to MCAP files in ``directory``; a context manager that drains and finishes.

    ``calibrations``: one :class:`CalibrationSet` per camera (by serial). ``registry``: the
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
        calibrations: Iterable[CalibrationSet],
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
        self._max_frame_wait_s = max_frame_wait_s
        self._retry_ns = int(retry_interval_s * 1e9)
        self._max_ahead_ns = int(max_clock_ahead_s * 1e9)
        self._idle_s = min(fsync_interval_s, retry_interval_s)
        self._retention = (
            None
            if retention is None
            else RetentionRunner(
                self.directory, retention, self.metrics, clock, removal_sink, disk_usage
            )
        )
        self._index_sink = index_sink
        self._check_directory()
        self._lock = DirectoryLock(self.directory)
        try:
            self.repaired = repair_leftovers(self.directory)
        except BaseException:
            self._lock.release()
            raise
        self._writer = PickLogWriter(
            self.directory,
            FileHeader(cell, dict(self._cals), software_versions()),
            prefix=prefix,
            rotation=rotation,
            fsync_interval_s=fsync_interval_s,
            clock=clock,
        )
        self._cell = cell
        self._fsync_s = fsync_interval_s
        self._encoder_args = (frame_format, encoder_kind, encoder_workers, jpeg_quality)
        try:
            self._encoder = FrameEncoder(*self._encoder_args)
        except BaseException:
            self._writer.close()
            self._lock.release()
            raise
        self._cond = threading.Condition()
        self._queue: deque[_Item | FileHeader] = deque()
        self._frames_pending = 0
        self._recent: OrderedDict[tuple[str, str], None] = OrderedDict()
        self._recent_max = max(int(recent_ids), 1)
        self._closing = False
        self._closed = False
        self._failed_at_ns: int | None = None
        self._unwritable = False  # log() refuses picks until the writer writes again
        self.last_error: PickLogWriteError | None = None
        self._apply_retention()
        self._thread = threading.Thread(target=self._run, name="picklog-writer", daemon=True)
        self._thread.start()

    @staticmethod
    def _check_cals(calibrations: Iterable[CalibrationSet]) -> dict[str, CalibrationSet]:
        cals: dict[str, CalibrationSet] = {}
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
            with self._cond:
                if self._cals.get(pick.camera_serial) is cal:  # no calibration change meanwhile
                    return self._enqueue(resolved)

    def remember(self, keys: Iterable[tuple[str, str]]) -> None:
        """Treat these (camera, pick id) as logged (oldest first): a daemon restarting seeds
        them from the pick index, so a client's retry across the restart is a duplicate."""
        with self._cond:
            for key in keys:
                self._recent[key] = None
                self._recent.move_to_end(key)
            while len(self._recent) > self._recent_max:
                self._recent.popitem(last=False)

    def image_size_px(self, camera_serial: str) -> tuple[int, int] | None:
        """(width, height) the camera is calibrated for, or ``None`` for an unknown camera."""
        cal = self._cals.get(camera_serial)
        return None if cal is None else cal.image_size_px

    @property
    def retry_interval_s(self) -> float:
        """How often the writer tries again after a write error (a client's Retry-After)."""
        return self._retry_ns / 1e9

    @property
    def recent_ids(self) -> int:
        """How many (camera, pick id) the duplicate check remembers."""
        return self._recent_max

    def _enqueue(self, resolved: ResolvedPick) -> LogOutcome:
        """Append to the queue (``self._cond`` held) or drop and count."""
        pick = resolved.pick
        serial = pick.camera_serial
        if self._closing:
            raise PickLogClosed()
        key = (serial, pick.pick_id)
        if key in self._recent:
            self.metrics.picks_duplicate.labels(serial).inc()
            return LogOutcome.DUPLICATE
        if self._unwritable:
            self.metrics.picks_dropped.labels(serial, DropReason.WRITE_ERROR).inc()
            if pick.frame is not None:
                self.metrics.frames_dropped.labels(serial, DropReason.WRITE_ERROR).inc()
            return LogOutcome.NOT_WRITABLE
        if len(self._queue) >= self._max_picks:
            self.metrics.picks_dropped.labels(serial, DropReason.OVERLOAD).inc()
            if pick.frame is not None:
                self.metrics.frames_dropped.labels(serial, DropReason.OVERLOAD).inc()
            return LogOutcome.DROPPED
        self._recent[key] = None
        if len(self._recent) > self._recent_max:
            self._recent.popitem(last=False)
        choice = _NO_FRAME
        skipped = False
        if pick.frame is not None:
            choice = self._sampler.choose(serial, pick.outcome, pick.application)
            if not choice.keep:
                skipped = True
                self.metrics.frames_skipped.labels(serial).inc()
                resolved = dataclasses.replace(resolved, pick=dataclasses.replace(pick, frame=None))
                pick = resolved.pick
        drop = pick.frame is not None and self._frames_pending >= self._max_frames
        if drop:
            self.metrics.frames_dropped.labels(serial, DropReason.OVERLOAD).inc()
            # keep no reference: a queue of dropped 5 MP frames would hold gigabytes
            resolved = dataclasses.replace(resolved, pick=dataclasses.replace(pick, frame=None))
        elif pick.frame is not None:
            self._frames_pending += 1
        self._queue.append(_Item(resolved, drop, time.monotonic(), choice, skipped))
        self.metrics.queue_depth.set(len(self._queue))
        self._cond.notify()
        return LogOutcome.FRAME_DROPPED if drop else LogOutcome.QUEUED

    def set_calibrations(self, calibrations: Iterable[CalibrationSet]) -> None:
        """A calibration changed (activation, rollback): picks logged from now on use it, and the
        next pick starts a new file whose header records it."""
        cals = self._check_cals(calibrations)
        self.metrics.add_cameras(cals)
        with self._cond:
            self._cals = cals
            software = self._writer.header.software
            self._queue.append(FileHeader(self._cell, dict(cals), software))
            self._cond.notify()

    @property
    def queue_depth(self) -> int:
        with self._cond:
            return len(self._queue)

    def close(self) -> None:
        """Drain the queue, finish the open file and stop. Idempotent."""
        with self._cond:
            if self._closed:
                return
            self._closing = True
            self._cond.notify_all()
        self._thread.join()
        self._encoder.close()
        try:
            self._writer.close()
        except PickLogWriteError as exc:
            self._on_write_error(exc)
        finally:
            self._lock.release()
        self._closed = True

    def __enter__(self) -> PickLogger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the writer thread ------------------------------------------------------------------

    def _run(self) -> None:
        inflight: deque[tuple[_Item | FileHeader, Future[EncodedFrame] | None]] = deque()
        lookahead = self._encoder.workers + 1
        while True:
            with self._cond:
                while not self._queue and not inflight and not self._closing:
                    # while failing, wake often enough to try again every retry interval
                    self._cond.wait(self._idle_s if self._unwritable else self._fsync_s)
                    if not self._queue:
                        break
                self._fill(inflight, lookahead)
                self.metrics.queue_depth.set(len(self._queue))
                done = self._closing and not self._queue and not inflight
            if inflight:
                # no local keeps the pick: its frame is freed once written, not at the next pick
                try:
                    self._write_one(*inflight.popleft())
                except Exception:  # last resort: the writer thread must outlive any one pick
                    log.exception("pick log: unexpected error writing a pick; pick dropped")
                    self.metrics.write_errors.inc()
            else:
                self._tick()
            if done:
                return

    def _fill(
        self,
        inflight: deque[tuple[_Item | FileHeader, Future[EncodedFrame] | None]],
        lookahead: int,
    ) -> None:
        """Move queued picks to ``inflight``, handing their frames to the encoder (cond held)."""
        while self._queue and len(inflight) < lookahead:
            item = self._queue.popleft()
            fut = None
            if isinstance(item, _Item) and item.pick.frame is not None and not item.frame_dropped:
                fut = self._submit(item.pick.frame, item.choice)
            inflight.append((item, fut))

    def _submit(self, frame: NDArray[Any], choice: FrameChoice) -> Future[EncodedFrame]:
        """Hand ``frame`` to the encoder; a broken pool (a worker died) is replaced once."""
        try:
            return self._encoder.submit(frame, choice.fmt, choice.scale)
        except (BrokenExecutor, RuntimeError) as exc:
            log.error("pick log: encoder pool broken (%s); starting a new one", exc)
            self._encoder = FrameEncoder(*self._encoder_args)
        try:
            return self._encoder.submit(frame, choice.fmt, choice.scale)
        except (BrokenExecutor, RuntimeError) as exc:
            failed: Future[EncodedFrame] = Future()
            failed.set_exception(exc)
            return failed

    def _tick(self) -> None:
        try:
            self._writer.check_sync()
        except PickLogWriteError as exc:
            self._on_write_error(exc)
            return
        failed = self._failed_at_ns
        if failed is None or self._clock() - failed < self._retry_ns:
            return
        self._apply_retention()  # a disk filled by anything: free what the budget says
        try:  # no pick comes while log() refuses them: try a new file without one
            self._writer.probe()
        except PickLogWriteError as exc:
            self._on_write_error(exc)
            return
        self._recovered()

    def _recovered(self) -> None:
        log.warning("pick log: writing again after an error")
        self._failed_at_ns = None
        self.metrics.writable.set(1)
        with self._cond:
            self._unwritable = False

    def _write_one(self, item: _Item | FileHeader, fut: Future[EncodedFrame] | None) -> None:
        if isinstance(item, FileHeader):
            self._writer.set_header(item)
            return
        pick = item.pick
        serial = pick.camera_serial
        encoded: EncodedFrame | None = None
        if fut is not None:
            wait = None
            if self._max_frame_wait_s is not None:
                wait = max(0.0, item.enqueued_s + self._max_frame_wait_s - time.monotonic())
            try:
                encoded = fut.result(wait)
            except TimeoutError:
                # the metadata's deadline: write the pick now, without its frame
                self.metrics.frames_dropped.labels(serial, DropReason.LATE).inc()
            except (ValueError, cv2.error, BrokenExecutor, RuntimeError) as exc:
                log.error("pick %s: frame not encoded: %s", pick.pick_id, exc)
                self.metrics.frames_dropped.labels(serial, DropReason.ENCODE_ERROR).inc()
            fut.add_done_callback(self._release_frame)
        now = self._clock()
        if self._failed_at_ns is not None and now - self._failed_at_ns < self._retry_ns:
            self._count_lost(pick, encoded)
            return
        messages = pick_messages(
            item.resolved,
            encoded,
            frame_dropped=item.frame_dropped,
            frame_skipped=item.frame_skipped,
        )
        try:
            path, seq = self._writer.write_pick(pick.time_ns, messages, serial)
        except PickLogWriteError as exc:
            self._on_write_error(exc)
            self._count_lost(pick, encoded)
            return
        except PickNotWritten as exc:
            log.error("pick %r dropped: %s; the next pick starts a new file", pick.pick_id, exc)
            self.metrics.write_errors.inc()
            self._count_lost(pick, encoded, DropReason.INVALID)
            if self._writer.finished:
                self._after_rotation()
            return
        if self._failed_at_ns is not None:
            self._recovered()
        self.metrics.picks_logged.labels(serial).inc()
        current = self._writer.current
        if self._retention is not None:
            self._retention.set_open_bytes(current.size_bytes if current is not None else 0)
        if encoded is not None:
            self.metrics.frames_kept.labels(serial).inc()
        if self._writer.finished:
            self._after_rotation()
        if self._index_sink is not None:
            rms = pick.reprojection_rms_px
            entry = PickIndexEntry(
                pick_id=pick.pick_id,
                camera=serial,
                time_ns=pick.time_ns,
                outcome=pick.outcome.value,
                inliers=pick.inliers,
                file=path,
                sequence=seq,
                reprojection_rms_px=None if math.isnan(rms) else float(rms),  # NaN: not given
            )
            try:
                self._index_sink(entry)
            except Exception:  # the index is rebuilt from the files; the pick is written
                log.exception("pick log: index sink failed for pick %s", pick.pick_id)

    def _release_frame(self, _: Future[EncodedFrame]) -> None:
        with self._cond:
            self._frames_pending -= 1

    def _count_lost(
        self,
        pick: Pick,
        encoded: EncodedFrame | None,
        reason: DropReason = DropReason.WRITE_ERROR,
    ) -> None:
        with self._cond:  # not written: a retry of this pick must be
            self._recent.pop((pick.camera_serial, pick.pick_id), None)
        self.metrics.picks_dropped.labels(pick.camera_serial, reason).inc()
        if encoded is not None:
            self.metrics.frames_dropped.labels(pick.camera_serial, reason).inc()

    def _on_write_error(self, exc: PickLogWriteError) -> None:
        self.metrics.write_errors.inc()
        self.metrics.writable.set(0)
        if self._failed_at_ns is None:
            log.error(
                "pick log: %s; dropping picks, retrying every %.1f s", exc, self._retry_ns / 1e9
            )
        self._failed_at_ns = self._clock()
        self.last_error = exc
        with self._cond:
            self._unwritable = True

    def _after_rotation(self) -> None:
        self._writer.finished.clear()
        self._apply_retention()

    def _apply_retention(self) -> None:
        if self._retention is not None:
            self._retention.run()
