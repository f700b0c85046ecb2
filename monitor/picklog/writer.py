"""Crash-safe MCAP pick-log files: one chunk per pick, ``*.mcap.active`` until finished.

Layout of a file: header, metadata (``calwatch``: cell, cameras, software versions; one
``calibration/<serial>`` record per camera with its artefact versions), one JSON attachment per
camera with the full calibration set, then a first chunk with every schema, channel and the
``CameraCalibration`` message of each camera, then one chunk per pick. A pick's chunk holds its
small messages first and its frame last and is closed with ``Writer.flush()`` (mcap >= 1.6), so a
crash tears at most the pick being written. Chunks are not compressed (PNG/JPEG are already).

The file is ``<prefix>-<UTC time>-<n>.mcap.active`` while open; :meth:`PickFile.finish` writes the
summary, fsyncs, renames it to ``.mcap`` and fsyncs the directory. :class:`PickLogWriter` rotates
by size and duration at pick boundaries and fsyncs on a short timer.
"""

from __future__ import annotations

import contextlib
import importlib.metadata as md
import json
import logging
import os
import platform
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import BinaryIO

import cv2
import mcap
import numpy as np
from mcap.writer import CompressionType, Writer

from monitor.picklog.calibration import CalibrationSet
from monitor.picklog.errors import PickLogWriteError
from monitor.picklog.schemas import Channels, Topics, camera_calibration_message, register_channels

__all__ = [
    "ACTIVE_SUFFIX",
    "FINISHED_SUFFIX",
    "FileHeader",
    "PickFile",
    "PickLogWriter",
    "Rotation",
    "fsync_dir",
    "software_versions",
]

log = logging.getLogger(__name__)

ACTIVE_SUFFIX = ".mcap.active"
FINISHED_SUFFIX = ".mcap"
_NO_SPLIT = 1 << 40  # chunk_size: a chunk is closed by flush() only, i.e. once per pick


def software_versions() -> dict[str, str]:
    """Versions that go into every file's header metadata."""

    def version(dist: str) -> str:
        try:
            return md.version(dist)
        except md.PackageNotFoundError:
            return "not installed"

    return {
        "calwatch": version("calwatch"),
        "python": platform.python_version(),
        "mcap": version("mcap"),
        "opencv": str(cv2.__version__),
        "numpy": str(np.__version__),
        "host": platform.node(),
    }


def fsync_dir(directory: Path) -> None:
    """fsync a directory so a rename or a new file in it survives power loss."""
    fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@dataclass(frozen=True)
class FileHeader:
    """What every file repeats at its start so that it stands alone."""

    cell: str
    calibrations: Mapping[str, CalibrationSet]
    software: dict[str, str] = field(default_factory=software_versions)


@dataclass(frozen=True)
class Rotation:
    """Start a new file at the next pick boundary past ``max_bytes`` or ``max_duration_s``."""

    max_bytes: int = 512 * 1024 * 1024
    max_duration_s: float = 3600.0


class PickFile:
    """One open ``*.mcap.active`` file. Not thread-safe: one writer thread owns it."""

    def __init__(self, path: Path, header: FileHeader, now_ns: int) -> None:
        self.path = path
        self.opened_ns = now_ns
        self.picks = 0
        self._lock = threading.Lock()  # the syncer thread fsyncs while the writer writes
        self._closed = False
        self._stream: BinaryIO = open(path, "xb")  # noqa: SIM115 (closed by finish/abandon)
        try:
            self._writer = Writer(
                self._stream, chunk_size=_NO_SPLIT, compression=CompressionType.NONE
            )
            self._writer.start(
                profile="", library=f"calwatch picklog / mcap-python {mcap.__version__}"
            )
            self._write_header(header, now_ns)
            self.sync()
            fsync_dir(path.parent)
        except BaseException:
            self.abandon()
            with contextlib.suppress(OSError):
                path.unlink()  # holds no pick yet: leave no empty leftover behind
            raise

    def _write_header(self, header: FileHeader, now_ns: int) -> None:
        serials = sorted(header.calibrations)
        self._writer.add_metadata(
            "calwatch",
            {
                "cell": header.cell,
                "cameras": ",".join(serials),
                "opened_ns": str(now_ns),
                **{f"version.{k}": v for k, v in header.software.items()},
            },
        )
        for serial in serials:
            cal = header.calibrations[serial]
            self._writer.add_metadata(
                f"calibration/{serial}",
                {"setup": cal.setup.value, "lens": cal.lens}
                | {f"{kind}.version": str(v) for kind, v in sorted(cal.versions.items())},
            )
            self._writer.add_attachment(
                create_time=now_ns,
                log_time=now_ns,
                name=f"calibration/{serial}.json",
                media_type="application/json",
                data=json.dumps(cal.to_dict(), sort_keys=True).encode(),
            )
        self.channels: Channels = register_channels(self._writer, serials)
        for serial in serials:
            self._writer.add_message(
                self.channels[Topics.calibration(serial)],
                log_time=now_ns,
                data=camera_calibration_message(header.calibrations[serial], now_ns),
                publish_time=now_ns,
                sequence=0,
            )
        self._writer.flush()  # type: ignore[no-untyped-call]

    @property
    def size_bytes(self) -> int:
        return self._stream.tell()

    def write_pick(self, time_ns: int, messages: Sequence[tuple[str, bytes]], now_ns: int) -> int:
        """Write one pick's messages (frame last) as one chunk; return its sequence number."""
        self.picks += 1
        for topic, data in messages:
            self._writer.add_message(
                self.channels[topic],
                log_time=time_ns,
                data=data,
                publish_time=now_ns,
                sequence=self.picks,
            )
        self._writer.flush()  # type: ignore[no-untyped-call]
        return self.picks

    def sync(self) -> None:
        """Flush Python's buffer and fsync (writer thread)."""
        self._stream.flush()
        os.fsync(self._stream.fileno())

    def fsync(self) -> None:
        """fsync what the writer has flushed so far (any thread); no-op once closed."""
        with self._lock:
            if not self._closed:
                os.fsync(self._stream.fileno())

    def finish(self) -> Path:
        """Write the summary, fsync, rename to ``.mcap`` and return the final path."""
        self._writer.finish()  # type: ignore[no-untyped-call]
        self.sync()
        with self._lock:
            self._closed = True
            self._stream.close()
        final = self.path.with_name(self.path.name.removesuffix(ACTIVE_SUFFIX) + FINISHED_SUFFIX)
        os.replace(self.path, final)
        fsync_dir(self.path.parent)
        return final

    def abandon(self) -> None:
        """Close without a summary (after a write error); start-up repair finishes it."""
        with self._lock:
            self._closed = True
            try:
                self._stream.close()
            except OSError as exc:
                log.debug("closing abandoned %s: %s", self.path, exc)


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
            final = path.with_name(path.name.removesuffix(ACTIVE_SUFFIX) + FINISHED_SUFFIX)
            if not path.exists() and not final.exists():
                return path

    def _open(self, now_ns: int) -> PickFile:
        path = self._new_path(now_ns)
        try:
            f = PickFile(path, self.header, now_ns)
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

    def write_pick(self, time_ns: int, messages: Sequence[tuple[str, bytes]]) -> tuple[Path, int]:
        """Write one pick; return (the file's final path, sequence number in it)."""
        self.check_sync()
        now = self.clock()
        f = self._file
        if f is not None and f.picks > 0 and self._needs_rotation(f, now):
            self.rotate()
            f = None
        if f is None:
            f = self._open(now)
            self._rotate_next = False
        try:
            seq = f.write_pick(time_ns, messages, now)
        except OSError as exc:
            self._fail(f)
            raise PickLogWriteError(str(f.path), exc.strerror or str(exc)) from exc
        with self._state:
            self._dirty = True
        final = f.path.with_name(f.path.name.removesuffix(ACTIVE_SUFFIX) + FINISHED_SUFFIX)
        return final, seq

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
        """Finish the open file (summary, fsync, rename); the next pick opens a new one."""
        f = self._file
        if f is None:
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
