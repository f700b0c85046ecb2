"""Frame and robot-pose sources: small protocols the monitor uses for real and virtual hardware.

A :class:`FrameSource` grabs grey frames with an integer-nanosecond UTC timestamp and raises
:class:`CameraUnavailable` when it cannot; a :class:`RobotPoseSource` gives the current
``T_base_flange``. The virtual cell implements both (``monitor.sim.cell``); image files are
read by :class:`ImageFilesSource` (URI ``files:<glob>``). A GenICam or RTDE adapter only has to
implement the protocol.
"""

from __future__ import annotations

import glob
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from registry.core.frames import FramedTransform
from registry.errors import CalwatchError, InvalidInput
from registry.io.images import read_grey

__all__ = [
    "CameraUnavailable",
    "Frame",
    "FrameSource",
    "ImageFilesSource",
    "RobotPoseSource",
    "StampedPose",
    "open_frame_source",
]

Clock = Callable[[], int]
"""Returns the current time, integer nanoseconds since the Unix epoch (UTC)."""


class CameraUnavailable(CalwatchError, ConnectionError):
    """A frame source cannot deliver a frame (disconnected, no files, unreadable)."""

    def __init__(self, source: str, reason: str) -> None:
        self.source = source
        self.reason = reason
        super().__init__(f"camera {source!r} unavailable: {reason}")


@dataclass(frozen=True, eq=False)
class Frame:
    """One grey frame (H, W) uint8 grabbed at ``stamp_ns`` (ns since the epoch, UTC)."""

    image: NDArray[np.uint8]
    stamp_ns: int
    source: str


@dataclass(frozen=True)
class StampedPose:
    """The robot's ``T_base_flange`` as reported at ``stamp_ns``."""

    T_base_flange: FramedTransform
    stamp_ns: int


@runtime_checkable
class FrameSource(Protocol):
    """Anything that grabs frames."""

    @property
    def name(self) -> str:
        """Human name of the source (for messages and logs)."""
        ...

    def grab(self) -> Frame:
        """The next frame; raises CameraUnavailable when there is none."""
        ...


@runtime_checkable
class RobotPoseSource(Protocol):
    """Anything that reports the robot's current flange pose."""

    def current_pose(self) -> StampedPose:
        """``T_base_flange`` now."""
        ...


class ImageFilesSource:
    """Frames from image files matching a glob, in name order, cycling; grey-converted."""

    def __init__(self, pattern: str, clock: Clock) -> None:
        self.pattern = pattern
        self._clock = clock
        self._files = sorted(Path(p) for p in glob.glob(pattern))
        self._next = 0

    @property
    def name(self) -> str:
        """``files:<glob>``."""
        return f"files:{self.pattern}"

    def grab(self) -> Frame:
        """Read the next file; raises CameraUnavailable if none match or one is unreadable."""
        if not self._files:
            raise CameraUnavailable(self.name, "no image files match the pattern")
        path = self._files[self._next % len(self._files)]
        self._next += 1
        try:
            img = read_grey(path)  # 10/12/16-bit files as their bits say (Mono12 in 16-bit)
        except InvalidInput as exc:
            raise CameraUnavailable(self.name, f"cannot read image {path}") from exc
        return Frame(img, int(self._clock()), self.name)


def open_frame_source(uri: str, clock: Clock) -> FrameSource:
    """A frame source from a URI: ``files:<glob>`` (others: the virtual cell, adapters)."""
    kind, sep, rest = uri.partition(":")
    if kind == "files" and sep and rest:
        return ImageFilesSource(rest, clock)
    raise InvalidInput(f"unknown frame source {uri!r}: expected files:<glob>")
