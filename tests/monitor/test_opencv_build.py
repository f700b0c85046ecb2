"""Frame sources as the installed OpenCV can open them: no pipeline source that cannot work."""

from __future__ import annotations

import time

import cv2
import pytest
from pydantic import ValidationError

from monitor.check.capture import OpenCvSource
from monitor.check.sources import CameraUnavailable
from monitor.opencv_build import video_support
from tests.monitor.cellkit import camera_config

PIPELINE = "opencv:videotestsrc num-buffers=1 ! videoconvert ! appsink"


def test_video_support_is_read_from_the_build() -> None:
    v = video_support()
    info = cv2.getBuildInformation()
    assert v.opencv == cv2.__version__
    gst_line = next(line for line in v.build_lines if line.startswith("GStreamer:"))
    assert gst_line.split(":", 1)[1].strip() in info
    assert ("GStreamer: yes" in v.summary()) == v.gstreamer
    assert "CV_IMAGES" in v.backends  # image sequences: every build can read them


def test_a_pipeline_source_is_refused_at_config_load_without_gstreamer() -> None:
    """The pinned wheel has no GStreamer: the config says so when it is loaded, with the way
    out; a build with GStreamer accepts the same source."""
    if video_support().gstreamer:
        assert camera_config(source=PIPELINE).source == PIPELINE
        return
    with pytest.raises(ValidationError) as err:
        camera_config(source=PIPELINE)
    msg = str(err.value)
    assert "built without GStreamer" in msg and "files:<directory>/" in msg, msg
    assert "opencv:/dev/videoN" in msg and "calwatch doctor" in msg, msg
    # Devices, indexes, image sequences and capture-tool directories stay accepted.
    for ok in ("opencv:/dev/video0", "opencv:0", "opencv:frames/%03d.png", "files:/srv/cam0/"):
        assert camera_config(source=ok).source == ok


def test_the_source_itself_says_why_a_pipeline_cannot_open() -> None:
    if video_support().gstreamer:
        pytest.skip("this OpenCV has GStreamer")
    src = OpenCvSource(PIPELINE.removeprefix("opencv:"), time.time_ns)
    with pytest.raises(CameraUnavailable, match="built without GStreamer"):
        src.grab()
