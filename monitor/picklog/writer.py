"""The pick-log directory: files rotated at pick boundaries, fsync on a short timer.

Files are ``<prefix>-<UTC time>-<n>.mcap.active`` while open (:mod:`monitor.picklog.pickfile`);
rotation (by size, duration, or a new file header) finishes the file: summary, fsync, rename to
``.mcap``, fsync of the directory.

A pick the file cannot take (a value the MCAP encoder refuses) costs that pick only: the open file
is closed where its last complete pick ends (repaired and renamed, as after a crash), the error is
raised as :class:`PickNotWritten`, and the next pick starts a new file.
"""

from __future__ import annotations

import logging
import os
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from monitor.picklog.errors import PickLogError, PickLogWriteError, PickNotWritten
from monitor.picklog.pickfile import ACTIVE_SUFFIX, FileHeader, PickFile, finished_name, fsync_dir
from monitor.picklog.repair import repair_file

__all__ = ["PickLogWriter", "Rotation"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Rotation:
    """Start a new file at the next pick boundary past ``max_bytes`` or ``max_duration_s``."""

    max_bytes: int = 512 * 1024 * 1024
    max_duration_s: float = 3600.0


class PickLogWriter:
    """Files in ``directory``, rotated at pick boundaries; fsync every ``fsync_interval_s``.

    The fsync runs on its own thread so the writer never waits for the disk between picks; an
    fsync error is raised by the next :meth:`write_pick` or :meth:`check_sync`. ``clock``
    returns ns since the Unix epoch. Raises :class:`PickLogWriteError` for IO errors.
    """

    def __init__(
        self,
        directory: Path,
        header: FileHeader,
        *,
        prefix: str = "picks",
        rotation: Rotation | None = None,
        fsync_interval_s: float = 0.2,
        clock: Callable[[], int],
    ) -> None:
        self.directory = directory
        self.header = header
        self.prefix = prefix
        self.rotation = rotation or Rotation()
        self.fsync_interval_ns = int(fsync_interval_s * 1e9)
        self.clock = clock
        self.finished: list[Path] = []
        self._file: PickFile | None = None
        self._dirty = False
        self._counter = 0
        self._rotate_next = False
        self._state = threading.Lock()
        self._sync_error: tuple[Path, OSError] | None = None
        self._stop = threading.Event()
        self._syncer = threading.Thread(
            target=self._sync_loop, args=(fsync_interval_s,), name="picklog-fsync", daemon=True
        )
        self._syncer.start()

    def _sync_loop(self, interval_s: float) -> None:
        while not self._stop.wait(interval_s):
            with self._state:
                f, dirty, self._dirty = self._file, self._dirty, False
            if f is None or not dirty:
                continue
            try:
                f.fsync()
            except OSError as exc:
                with self._state:
                    self._sync_error = (f.path, exc)

    @property
    def current(self) -> PickFile | None:
        return self._file

    def set_header(self, header: FileHeader) -> None:
        """New calibration or cameras: the next pick starts a new file that records them."""
        self.header = header
        self._rotate_next = True

    def _new_path(self, now_ns: int) -> Path:
        stamp = datetime.fromtimestamp(now_ns / 1e9, UTC).strftime("%Y%m%dT%H%M%SZ")
        while True:
            self._counter += 1
            path = self.directory / f"{self.prefix}-{stamp}-{self._counter:04d}{ACTIVE_SUFFIX}"
            final = finished_name(path)
            if not path.exists() and not final.exists():
                return path

    def _open(self, now_ns: int, first_time_ns: int | None) -> PickFile:
        path = self._new_path(now_ns)
        try:
            f = PickFile(path, self.header, now_ns, first_time_ns)
        except OSError as exc:
            raise PickLogWriteError(str(path), exc.strerror or str(exc)) from exc
        log.info("pick log: opened %s", path)
        with self._state:
            self._file = f
        return f

    def _needs_rotation(self, f: PickFile, now_ns: int) -> bool:
        if self._rotate_next or f.size_bytes >= self.rotation.max_bytes:
            return True
        return now_ns - f.opened_ns >= self.rotation.max_duration_s * 1e9

    def write_pick(
        self, time_ns: int, messages: Sequence[tuple[str, bytes]], camera: str | None = None
    ) -> tuple[Path, int]:
        """Write one pick of ``camera``; return (the file's final path, sequence number in it).

        Raises :class:`PickLogWriteError` for IO errors (the file is abandoned) and
        :class:`PickNotWritten` for a pick the file cannot take (the file is closed at its last
        complete pick; the next pick opens a new one)."""
        self.check_sync()
        now = self.clock()
        f = self._file
        if f is not None and f.picks == 0 and self._rotate_next:
            self._discard(f)  # opened by probe() under the previous header, holds no pick
            f = None
        if f is not None and f.picks > 0 and self._needs_rotation(f, now):
            self.rotate()
            f = None
        if f is None:
            f = self._open(now, time_ns)
            self._rotate_next = False
        try:
            seq = f.write_pick(time_ns, messages, now, camera)
        except OSError as exc:
            self._fail(f)
            raise PickLogWriteError(str(f.path), exc.strerror or str(exc)) from exc
        except Exception as exc:  # any encoder error: its state is unknown, drop the file
            self._salvage(f)
            raise PickNotWritten(
                str(finished_name(f.path)), f"{type(exc).__name__}: {exc}"
            ) from exc
        with self._state:
            self._dirty = True
        return finished_name(f.path), seq

    def probe(self) -> None:
        """Open the next file now if none is open (after a write error: can the log write
        again?); raises :class:`PickLogWriteError` when it cannot."""
        if self._file is None:
            self._open(self.clock(), None)
            self._rotate_next = False

    def _discard(self, f: PickFile) -> None:
        """Drop an open file that holds no pick (nothing of value is lost)."""
        self._fail(f)
        try:
            f.path.unlink()
        except OSError as exc:
            log.warning("pick log: cannot remove the empty file %s: %s", f.path, exc)

    def _salvage(self, f: PickFile) -> None:
        """Close ``f`` where its last complete pick ends, as start-up repair would, and rename
        it ``.mcap``; if that fails it stays ``.mcap.active`` for the next start's repair."""
        self._fail(f)
        try:
            report = repair_file(f.path)
            final = report.output or finished_name(f.path)
            if report.in_place:
                os.replace(f.path, finished_name(f.path))
                final = finished_name(f.path)
            else:  # damaged on disk too: the intact picks are in the copy, the original kept
                os.replace(f.path, f.path.with_name(f.path.name + ".corrupt"))
            fsync_dir(final.parent)
        except (PickLogError, OSError) as exc:
            log.error("pick log: %s left for repair at the next start: %s", f.path, exc)
            return
        log.warning("pick log: closed %s at its last complete pick (%d picks)", final, f.picks - 1)
        self.finished.append(final)

    def _fail(self, f: PickFile) -> None:
        f.abandon()
        with self._state:
            self._file = None
            self._dirty = False

    def check_sync(self) -> None:
        """Raise :class:`PickLogWriteError` if the background fsync failed (file abandoned)."""
        with self._state:
            err, self._sync_error = self._sync_error, None
        if err is None:
            return
        path, exc = err
        f = self._file
        if f is not None and f.path == path:
            self._fail(f)
        raise PickLogWriteError(str(path), f"fsync failed: {exc.strerror or exc}") from exc

    def rotate(self) -> Path | None:
        """Finish the open file (summary, fsync, rename); the next pick opens a new one. A file
        that holds no pick (opened by :meth:`probe`) is removed instead."""
        f = self._file
        if f is None:
            return None
        if f.picks == 0:
            self._discard(f)
            return None
        with self._state:
            self._file = None
            self._dirty = False
        try:
            final = f.finish()
        except OSError as exc:
            f.abandon()
            raise PickLogWriteError(str(f.path), exc.strerror or str(exc)) from exc
        log.info("pick log: finished %s (%d picks)", final, f.picks)
        self.finished.append(final)
        return final

    def close(self) -> Path | None:
        """Stop the fsync thread and finish the open file."""
        self._stop.set()
        self._syncer.join()
        return self.rotate()
