"""Opening a configured camera: the frame source behind its URI, and the robot pose source.

``opencv:<index|device path|file pattern|GStreamer pipeline>`` is an OpenCV ``VideoCapture``
(a pipeline is recognised by its ``!`` and needs an OpenCV built with GStreamer:
:mod:`monitor.opencv_build`), ``files:<glob>`` image files replayed, ``files:<directory>/`` the
newest frames a vendor capture tool writes (:mod:`monitor.check.spool`), ``sim:<scenario>[:seed]``
the virtual cell (which also reports the robot pose). Every source is a context manager.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from types import TracebackType

import cv2
import numpy as np

from monitor.check.sources import (
    CameraUnavailable,
    Clock,
    Frame,
    FrameSource,
    RobotPoseSource,
    open_frame_source,
)
from monitor.check.spool import SpoolDirectorySource
from monitor.config import CameraConfig
from monitor.opencv_build import gstreamer_refusal
from monitor.sim.cell import VirtualCamera, VirtualCell, VirtualRobot
from monitor.sim.scenarios import make_scenario
from registry.core.frames import FramedTransform
from registry.errors import InvalidInput

__all__ = [
    "CameraHandle",
    "OpenCvSource",
    "check_pose",
    "open_camera",
    "open_configured_camera",
    "required_check_pose",
]

log = logging.getLogger(__name__)


class OpenCvSource:
    """Frames from an OpenCV ``VideoCapture``, opened lazily and re-opened after a failure.

    ``target``: a device index (``"0"``), a device path or file pattern (``/dev/video0``,
    ``frames/%03d.png``), or a GStreamer pipeline (contains ``!``, opened with CAP_GSTREAMER).
    """

    def __init__(self, target: str, clock: Clock) -> None:
        self.target = target
        self._clock = clock
        self._cap: cv2.VideoCapture | None = None
        self._lock = threading.Lock()

    @property
    def name(self) -> str:
        return f"opencv:{self.target}"

    def _open(self) -> cv2.VideoCapture:
        if self.target.isdigit():
            cap = cv2.VideoCapture(int(self.target))
        elif "!" in self.target:
            why = gstreamer_refusal(self.name)
            if why is not None:  # config load refuses this first; API users get the reason too
                raise CameraUnavailable(self.name, why)
            cap = cv2.VideoCapture(self.target, cv2.CAP_GSTREAMER)
        else:
            cap = cv2.VideoCapture(self.target)
        if not cap.isOpened():
            cap.release()
            raise CameraUnavailable(self.name, "VideoCapture cannot open it")
        return cap

    def grab(self) -> Frame:
        """The next frame, grey; raises CameraUnavailable when the device gives none."""
        with self._lock:
            if self._cap is None:
                self._cap = self._open()
            ok, img = self._cap.read()
            if not ok or img is None:
                self._cap.release()
                self._cap = None  # re-open at the next grab (unplugged and plugged back)
                raise CameraUnavailable(self.name, "VideoCapture returned no frame")
            stamp = int(self._clock())
        if img.ndim == 3:
            img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        return Frame(np.ascontiguousarray(img, dtype=np.uint8), stamp, self.name)

    def close(self) -> None:
        with self._lock:
            if self._cap is not None:
                self._cap.release()
                self._cap = None


@dataclass
class CameraHandle:
    """An opened camera: its frames, the robot pose source (virtual cell only), the cell."""

    frames: FrameSource
    robot: RobotPoseSource | None = None
    cell: VirtualCell | None = None

    def close(self) -> None:
        if isinstance(self.frames, OpenCvSource):
            self.frames.close()

    def __enter__(self) -> CameraHandle:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def open_camera(
    uri: str, clock: Clock, *, serial: str, fiducial: str, verify_fiducial: str | None = None
) -> CameraHandle:
    """The source of ``uri`` for camera ``serial`` (``fiducial``, ``verify_fiducial``: what a
    sim cell draws)."""
    kind, _, rest = uri.partition(":")
    if kind == "opencv":
        return CameraHandle(OpenCvSource(rest, clock))
    if kind == "files" and rest.endswith("/"):
        return CameraHandle(SpoolDirectorySource(rest.rstrip("/") or "/"))
    if kind == "sim":
        cell = make_scenario(
            rest, serial=serial, fiducial=fiducial, clock=clock, verify_fiducial=verify_fiducial
        )
        return CameraHandle(VirtualCamera(cell), VirtualRobot(cell), cell)
    return CameraHandle(open_frame_source(uri, clock))


def open_configured_camera(cfg: CameraConfig, clock: Clock = time.time_ns) -> CameraHandle:
    """:func:`open_camera` for a ``[[monitor.cameras]]`` entry (its source, serial and
    fiducials)."""
    return open_camera(
        cfg.source,
        clock,
        serial=cfg.serial,
        fiducial=cfg.fiducial,
        verify_fiducial=cfg.verify_fiducial,
    )


def check_pose(cfg: CameraConfig, camera: CameraHandle) -> FramedTransform | None:
    """``T_base_flange`` a check of ``cfg``'s camera is taken from: the robot's current pose,
    else the configured ``check_pose`` (``None``: neither)."""
    if camera.robot is not None:
        return camera.robot.current_pose().T_base_flange
    return cfg.T_base_flange()


def required_check_pose(
    cfg: CameraConfig, camera: CameraHandle, needed_for: str
) -> FramedTransform:
    """:func:`check_pose`, or InvalidInput naming what ``needed_for`` it (an eye-in-hand camera
    with neither a robot source nor ``check_pose``)."""
    pose = check_pose(cfg, camera)
    if pose is None:
        raise InvalidInput(
            f"camera {cfg.serial} is eye-in-hand: {needed_for} needs the robot's check pose "
            "(a robot source or check_pose in the config)"
        )
    return pose
