"""The pick log's writer thread: drains the queue in order and writes each pick as one chunk.

It hands frames to the encoder pool a few picks ahead, writes a pick without its frame when the
frame is not encoded ``max_frame_wait_s`` after ``log()``, and owns the write-error state: a
write error (disk full, unwritable directory) is logged, counted and exported, the pick is
dropped and the queue is marked unwritable (``log()`` refuses picks) until a pick, or a probe of
a new file every ``retry_interval_s``, is written again. A pick its file cannot hold is dropped
and counted alone. The files themselves (rotation, naming, finishing) are
:class:`~monitor.picklog.writer.PickLogWriter`'s.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import BrokenExecutor, Future
from pathlib import Path
from typing import Any

import cv2
from numpy.typing import NDArray

from monitor.picklog.budget import RetentionRunner
from monitor.picklog.encoder import EncodedFrame, EncoderKind, FrameEncoder, FrameFormat
from monitor.picklog.errors import PickLogWriteError, PickNotWritten
from monitor.picklog.frame_policy import FrameChoice
from monitor.picklog.messages import pick_messages
from monitor.picklog.metrics import DropReason, PickLogMetrics
from monitor.picklog.pick_queue import PickQueue, QueuedPick
from monitor.picklog.pick_rows import PickIndexEntry
from monitor.picklog.pickfile import FileHeader
from monitor.picklog.record import Pick
from monitor.picklog.writer import PickLogWriter

__all__ = ["EncoderArgs", "WriterThread"]

log = logging.getLogger(__name__)

EncoderArgs = tuple[FrameFormat, EncoderKind, int | None, int]
"""(format, kind, workers, JPEG quality) of :class:`~monitor.picklog.encoder.FrameEncoder`."""

_Inflight = deque[tuple[QueuedPick | FileHeader, Future[EncodedFrame] | None]]


class WriterThread:
    """Drain ``queue`` into ``writer`` on one thread (:meth:`start`, :meth:`stop`).

    ``clock``: ns since the Unix epoch. ``index_sink`` receives a :class:`PickIndexEntry` for each
    written pick; ``retention`` runs after each rotation and while the disk cannot be written.
    """

    def __init__(
        self,
        queue: PickQueue,
        writer: PickLogWriter,
        encoder_args: EncoderArgs,
        metrics: PickLogMetrics,
        *,
        clock: Callable[[], int],
        max_frame_wait_s: float | None,
        fsync_interval_s: float,
        retry_interval_s: float,
        retention: RetentionRunner | None,
        index_sink: Callable[[PickIndexEntry], None] | None,
    ) -> None:
        self.queue = queue
        self.writer = writer
        self.metrics = metrics
        self.index_sink = index_sink
        self.retry_ns = int(retry_interval_s * 1e9)
        self.last_error: PickLogWriteError | None = None
        self._encoder_args = encoder_args
        self.encoder = FrameEncoder(*encoder_args)
        self._clock = clock
        self._max_frame_wait_s = max_frame_wait_s
        self._fsync_s = fsync_interval_s
        self._idle_s = min(fsync_interval_s, retry_interval_s)
        self._retention = retention
        self._failed_at_ns: int | None = None
        self._thread = threading.Thread(target=self._run, name="picklog-writer", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        """Wait for the thread to drain the queue (the caller set ``queue.closing``), then stop
        the encoder and finish the open file."""
        self._thread.join()
        self.encoder.close()
        try:
            self.writer.close()
        except PickLogWriteError as exc:
            self._on_write_error(exc)

    def apply_retention(self) -> None:
        if self._retention is not None:
            self._retention.run()

    def _run(self) -> None:
        q = self.queue
        inflight: _Inflight = deque()
        lookahead = self.encoder.workers + 1
        while True:
            with q.cond:
                while not q.items and not inflight and not q.closing:
                    # while failing, wake often enough to try again every retry interval
                    q.cond.wait(self._idle_s if q.unwritable else self._fsync_s)
                    if not q.items:
                        break
                self._fill(inflight, lookahead)
                self.metrics.queue_depth.set(len(q.items))
                done = q.closing and not q.items and not inflight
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

    def _fill(self, inflight: _Inflight, lookahead: int) -> None:
        """Move queued picks to ``inflight``, handing their frames to the encoder (cond held)."""
        items = self.queue.items
        while items and len(inflight) < lookahead:
            item = items.popleft()
            fut = None
            if (
                isinstance(item, QueuedPick)
                and item.pick.frame is not None
                and not item.frame_dropped
            ):
                fut = self._submit(item.pick.frame, item.choice)
            inflight.append((item, fut))

    def _submit(self, frame: NDArray[Any], choice: FrameChoice) -> Future[EncodedFrame]:
        """Hand ``frame`` to the encoder; a broken pool (a worker died) is replaced once."""
        try:
            return self.encoder.submit(frame, choice.fmt, choice.scale)
        except (BrokenExecutor, RuntimeError) as exc:
            log.error("pick log: encoder pool broken (%s); starting a new one", exc)
            self.encoder = FrameEncoder(*self._encoder_args)
        try:
            return self.encoder.submit(frame, choice.fmt, choice.scale)
        except (BrokenExecutor, RuntimeError) as exc:
            failed: Future[EncodedFrame] = Future()
            failed.set_exception(exc)
            return failed

    def _tick(self) -> None:
        try:
            self.writer.check_sync()
        except PickLogWriteError as exc:
            self._on_write_error(exc)
            return
        failed = self._failed_at_ns
        if failed is None or self._clock() - failed < self.retry_ns:
            return
        self.apply_retention()  # a disk filled by anything: free what the budget says
        try:  # no pick comes while log() refuses them: try a new file without one
            self.writer.probe()
        except PickLogWriteError as exc:
            self._on_write_error(exc)
            return
        self._recovered()

    def _recovered(self) -> None:
        log.warning("pick log: writing again after an error")
        self._failed_at_ns = None
        self.metrics.writable.set(1)
        with self.queue.cond:
            self.queue.unwritable = False

    def _write_one(self, item: QueuedPick | FileHeader, fut: Future[EncodedFrame] | None) -> None:
        if isinstance(item, FileHeader):
            self.writer.set_header(item)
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
        if self._failed_at_ns is not None and now - self._failed_at_ns < self.retry_ns:
            self._count_lost(pick, encoded)
            return
        messages = pick_messages(
            item.resolved,
            encoded,
            frame_dropped=item.frame_dropped,
            frame_skipped=item.frame_skipped,
        )
        try:
            path, seq = self.writer.write_pick(pick.time_ns, messages, serial)
        except PickLogWriteError as exc:
            self._on_write_error(exc)
            self._count_lost(pick, encoded)
            return
        except PickNotWritten as exc:
            log.error("pick %r dropped: %s; the next pick starts a new file", pick.pick_id, exc)
            self.metrics.write_errors.inc()
            self._count_lost(pick, encoded, DropReason.INVALID)
            if self.writer.finished:
                self._after_rotation()
            return
        if self._failed_at_ns is not None:
            self._recovered()
        self.metrics.picks_logged.labels(serial).inc()
        current = self.writer.current
        if self._retention is not None:
            self._retention.set_open_bytes(current.size_bytes if current is not None else 0)
        if encoded is not None:
            self.metrics.frames_kept.labels(serial).inc()
        if self.writer.finished:
            self._after_rotation()
        if self.index_sink is not None:
            _index(self.index_sink, pick, path, seq)

    def _release_frame(self, _: Future[EncodedFrame]) -> None:
        with self.queue.cond:
            self.queue.frames_pending -= 1

    def _count_lost(
        self,
        pick: Pick,
        encoded: EncodedFrame | None,
        reason: DropReason = DropReason.WRITE_ERROR,
    ) -> None:
        with self.queue.cond:  # not written: a retry of this pick must be
            self.queue.recent.pop((pick.camera_serial, pick.pick_id), None)
        self.metrics.picks_dropped.labels(pick.camera_serial, reason).inc()
        if encoded is not None:
            self.metrics.frames_dropped.labels(pick.camera_serial, reason).inc()

    def _on_write_error(self, exc: PickLogWriteError) -> None:
        self.metrics.write_errors.inc()
        self.metrics.writable.set(0)
        if self._failed_at_ns is None:
            log.error(
                "pick log: %s; dropping picks, retrying every %.1f s", exc, self.retry_ns / 1e9
            )
        self._failed_at_ns = self._clock()
        self.last_error = exc
        with self.queue.cond:
            self.queue.unwritable = True

    def _after_rotation(self) -> None:
        self.writer.finished.clear()
        self.apply_retention()


def _index(sink: Callable[[PickIndexEntry], None], pick: Pick, path: Path, seq: int) -> None:
    rms = pick.reprojection_rms_px
    entry = PickIndexEntry(
        pick_id=pick.pick_id,
        camera=pick.camera_serial,
        time_ns=pick.time_ns,
        outcome=pick.outcome.value,
        inliers=pick.inliers,
        file=path,
        sequence=seq,
        reprojection_rms_px=None if math.isnan(rms) else float(rms),  # NaN: not given
    )
    try:
        sink(entry)
    except Exception:  # the index is rebuilt from the files; the pick is written
        log.exception("pick log: index sink failed for pick %s", pick.pick_id)
