"""One pick-log file: ``*.mcap.active`` with one chunk per pick, finished and renamed.

Layout: header, metadata (``calwatch``: cell, cameras, software versions; one
``calibration/<serial>`` record per camera with its artefact versions), one JSON attachment per
camera with the full calibration set, then a first chunk with every schema, channel and the
``CameraCalibration`` message of each camera, then one chunk per pick. A pick's chunk holds its
small messages first and its frame last and is closed with ``Writer.flush()`` (mcap >= 1.6), so a
crash tears at most the pick being written. Chunks are not compressed (PNG/JPEG are already).
"""

from __future__ import annotations

import contextlib
import importlib.metadata as md
import json
import logging
import os
import platform
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import cv2
import mcap
import numpy as np
from mcap.writer import CompressionType, Writer

from monitor.picklog.calibration import PickCalibration
from monitor.picklog.schemas import Channels, Topics, camera_calibration_message, register_channels

__all__ = [
    "ACTIVE_SUFFIX",
    "FINISHED_SUFFIX",
    "FileHeader",
    "PickFile",
    "finished_name",
    "fsync_dir",
    "software_versions",
]

log = logging.getLogger(__name__)

ACTIVE_SUFFIX = ".mcap.active"
FINISHED_SUFFIX = ".mcap"
_NO_SPLIT = 1 << 40  # chunk_size: a chunk is closed by flush() only, i.e. once per pick


def finished_name(path: Path) -> Path:
    """``x.mcap.active`` -> ``x.mcap``."""
    return path.with_name(path.name.removesuffix(ACTIVE_SUFFIX) + FINISHED_SUFFIX)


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
    calibrations: Mapping[str, PickCalibration]
    software: dict[str, str] = field(default_factory=software_versions)


class PickFile:
    """One open ``*.mcap.active`` file. Not thread-safe: one writer thread owns it."""

    def __init__(
        self, path: Path, header: FileHeader, now_ns: int, first_time_ns: int | None = None
    ) -> None:
        self.path = path
        self.opened_ns = now_ns
        self.picks = 0
        self._calibrations = dict(header.calibrations)
        stamp = now_ns if first_time_ns is None else min(now_ns, first_time_ns)
        self._calibration_ns = dict.fromkeys(self._calibrations, stamp)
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
            self._write_header(header, now_ns, stamp)
            self.sync()
            fsync_dir(path.parent)
        except BaseException:
            self.abandon()
            with contextlib.suppress(OSError):
                path.unlink()  # holds no pick yet: leave no empty leftover behind
            raise

    def _write_header(self, header: FileHeader, now_ns: int, stamp_ns: int) -> None:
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
                | {f"{kind}.version": str(v) for kind, v in sorted(cal.versions.items())}
                | {f"grasp.{g.label}.version": str(g.version) for g in cal.grasps}
                | dict(cal.extra),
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
            self._add_calibration(serial, stamp_ns, now_ns)
        self._writer.flush()  # type: ignore[no-untyped-call]

    def _add_calibration(self, serial: str, stamp_ns: int, now_ns: int) -> None:
        self._writer.add_message(
            self.channels[Topics.calibration(serial)],
            log_time=stamp_ns,
            data=camera_calibration_message(self._calibrations[serial], stamp_ns),
            publish_time=now_ns,
            sequence=0,
        )
        self._calibration_ns[serial] = stamp_ns

    @property
    def size_bytes(self) -> int:
        return self._stream.tell()

    def write_pick(
        self,
        time_ns: int,
        messages: Sequence[tuple[str, bytes]],
        now_ns: int,
        camera: str | None = None,
    ) -> int:
        """Write one pick's messages (frame last) as one chunk; return its sequence number.

        ``camera``: the pick's camera serial; a pick captured before that camera's
        ``CameraCalibration`` stamp gets a new one at its own time, first in its chunk. Raises
        ValueError, before anything is written, for a time MCAP cannot hold (uint64 ns)."""
        if not 0 <= time_ns < 2**64 or not 0 <= now_ns < 2**64:
            raise ValueError(f"log time {time_ns} ns is outside MCAP's uint64 range")
        stamp = self._calibration_ns.get(camera) if camera is not None else None
        if camera is not None and stamp is not None and time_ns < stamp:
            self._add_calibration(camera, time_ns, now_ns)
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
        final = finished_name(self.path)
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
