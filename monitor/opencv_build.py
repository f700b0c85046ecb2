"""What the installed OpenCV can open: its video I/O backends, from the build itself.

The pip wheels (``opencv-contrib-python-headless``) are built without GStreamer: a
``VideoCapture`` on a pipeline string then fails without saying why. This module reads
``cv2.getBuildInformation()`` (the "Video I/O" section, for people) and
``cv2.videoio_registry`` (what can be opened now, plugins included) so that a pipeline source is
refused when the config is loaded, with the reason and what to do instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import cv2

__all__ = ["VideoSupport", "gstreamer_refusal", "video_support"]


@dataclass(frozen=True)
class VideoSupport:
    """The video I/O of this OpenCV: version, the build's "Video I/O" lines, usable backends."""

    opencv: str
    build_lines: tuple[str, ...]  # e.g. "GStreamer: NO", "v4l/v4l2: YES (linux/videodev2.h)"
    backends: tuple[str, ...]  # usable now: "FFMPEG", "V4L2", "CV_IMAGES", ...
    gstreamer: bool

    def summary(self) -> str:
        """One line for the daemon's start-up log and ``calwatch doctor``."""
        gst = "yes" if self.gstreamer else "no (pipeline sources refused)"
        return f"OpenCV {self.opencv} video I/O: {', '.join(self.backends)}; GStreamer: {gst}"


def _build_lines(info: str) -> tuple[str, ...]:
    lines: list[str] = []
    inside = False
    for raw in info.splitlines():
        if raw.strip() == "Video I/O:":
            inside = True
            continue
        if inside:
            if raw.strip() and not raw.startswith("    "):
                break  # the next section
            if raw.startswith("    ") and not raw.startswith("      ") and raw.strip():
                key, _, value = raw.strip().partition(":")
                lines.append(f"{key}: {value.strip()}")
    return tuple(lines)


@cache
def video_support() -> VideoSupport:
    """This process's OpenCV video I/O (computed once)."""
    reg = cv2.videoio_registry
    usable = sorted({reg.getBackendName(b) for b in reg.getBackends() if reg.hasBackend(b)})
    return VideoSupport(
        opencv=cv2.__version__,
        build_lines=_build_lines(cv2.getBuildInformation()),
        backends=tuple(usable),
        gstreamer=bool(reg.hasBackend(cv2.CAP_GSTREAMER)),
    )


def gstreamer_refusal(source: str) -> str | None:
    """Why ``source`` (an ``opencv:`` pipeline) cannot work here, or None when it can."""
    v = video_support()
    if v.gstreamer:
        return None
    return (
        f"frame source {source!r} is a GStreamer pipeline, but this OpenCV {v.opencv} is built "
        "without GStreamer (cv2.getBuildInformation(): GStreamer: NO; the pip wheels never have "
        "it): use opencv:/dev/videoN for a V4L2 camera, files:<directory>/ fed by the camera "
        "vendor's capture tool for GigE/USB3 Vision cameras, or install an OpenCV built with "
        "GStreamer into the venv (`calwatch doctor` lists what this one can open)"
    )
