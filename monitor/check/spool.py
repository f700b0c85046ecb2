"""Frames from a directory a vendor capture tool writes into: ``files:<directory>/``.

The route for industrial GigE Vision / USB3 Vision cameras, which OpenCV's wheels cannot open:
the vendor's own tool (pylon, Spinnaker, Vimba, eBUS, ...) saves frames as image files into one
directory, and calwatch reads them. The trailing ``/`` tells this source from ``files:<glob>``
(a fixed set of files, replayed in order).

Each :meth:`SpoolDirectorySource.grab` returns the newest complete image written after the
previous grab's, waiting up to ``wait_s`` for one, so a check never uses a frame twice or one
from before it started:

- only names ending in an image suffix (``.png``, ``.tif``, ...) and not starting with ``.`` are
  read: a tool that writes ``frame.png.tmp`` or ``.frame.png`` and renames it is never read half
  written;
- a file modified less than ``settle_s`` ago is still being written and waits; one that then
  does not decode (a truncated PNG) is skipped with a warning, never delivered;
- a file older than ``max_age_s`` is stale (the tool stopped): no frame, CameraUnavailable
  naming the newest file and its age;
- the frame's stamp is the file's modification time (when the tool wrote it), on the wall clock.

calwatch never deletes or moves the files: pruning them is the capture tool's job (or a ring of
fixed names it overwrites, each rewrite then being a new frame).
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable
from pathlib import Path

from monitor.check.sources import CameraUnavailable, Clock, Frame
from registry.errors import InvalidInput
from registry.io.images import IMAGE_SUFFIXES, read_grey

__all__ = ["SpoolDirectorySource"]

log = logging.getLogger(__name__)


class SpoolDirectorySource:
    """The newest complete image in ``directory`` per grab (see the module docstring)."""

    def __init__(
        self,
        directory: str | Path,
        *,
        wall: Clock = time.time_ns,
        sleep: Callable[[float], None] = time.sleep,
        wait_s: float = 5.0,
        settle_s: float = 0.2,
        max_age_s: float = 10.0,
    ) -> None:
        self.directory = Path(directory)
        self._wall = wall
        self._sleep = sleep
        self.wait_s = wait_s
        self.settle_s = settle_s
        self.max_age_s = max_age_s
        self._last_ns = 0  # mtime of the last delivered file
        self._bad: set[tuple[str, int]] = set()  # (name, mtime) that did not decode

    @property
    def name(self) -> str:
        """``files:<directory>/``."""
        return f"files:{self.directory}/"

    def _scan(self) -> list[tuple[int, Path]]:
        try:
            entries = list(os.scandir(self.directory))
        except OSError as exc:
            raise CameraUnavailable(
                self.name, f"cannot list the directory: {exc.strerror}"
            ) from exc
        out = []
        for e in entries:
            if e.name.startswith(".") or Path(e.name).suffix.lower() not in IMAGE_SUFFIXES:
                continue
            try:
                st = e.stat()
            except OSError:  # renamed or deleted by the tool meanwhile
                continue
            out.append((st.st_mtime_ns, Path(e.path)))
        return sorted(out, reverse=True)

    def grab(self) -> Frame:
        """The next new complete frame; raises CameraUnavailable when none comes in time."""
        waited = 0.0
        while True:
            now = self._wall()
            files = self._scan()
            for mtime, path in files:
                if mtime <= self._last_ns or now - mtime > self.max_age_s * 1e9:
                    break  # newest first: the rest is older still
                if now - mtime < self.settle_s * 1e9 or (path.name, mtime) in self._bad:
                    continue  # still being written / already found broken
                try:
                    img = read_grey(path)
                except InvalidInput:
                    self._bad.add((path.name, mtime))
                    log.warning(
                        "%s: skipping %s: does not decode (partial or corrupt)", self.name, path
                    )
                    continue
                self._last_ns = mtime
                return Frame(img, mtime, self.name)
            if waited >= self.wait_s:
                raise CameraUnavailable(self.name, self._why_none(files, now))
            step = min(0.05, self.settle_s / 2)
            self._sleep(step)
            waited += step

    def _why_none(self, files: list[tuple[int, Path]], now: int) -> str:
        if not files:
            return (
                f"no image files ({', '.join(IMAGE_SUFFIXES)}) in the directory: is the capture "
                "tool writing into it?"
            )
        mtime, path = files[0]
        age = (now - mtime) / 1e9
        if mtime <= self._last_ns:
            return f"no new image within {self.wait_s:g} s (newest {path.name}, already used)"
        return (
            f"no new complete image within {self.wait_s:g} s (newest {path.name}, {age:.1f} s "
            f"old; frames older than {self.max_age_s:g} s are stale)"
        )
