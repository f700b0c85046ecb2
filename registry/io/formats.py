"""Names of the interchange formats and the float text every writer uses."""

from __future__ import annotations

from enum import StrEnum

__all__ = ["IMPORT_ONLY", "FileFormat", "float_text"]


class FileFormat(StrEnum):
    CALWATCH_JSON = "calwatch-json"
    CAMERA_INFO = "camera-info"
    OPENCV = "opencv"
    OPENCV_JSON = "opencv-json"
    TF = "tf"
    POSE = "pose"
    """One robot pose row in a stated pose format (``registry.io.poses``): hand-eye, grasp."""
    EASY_HANDEYE = "easy-handeye"
    """easy_handeye2 ``.calib`` YAML (``registry.io.easy_handeye``): hand-eye."""
    MOVEIT = "moveit"
    """MoveIt Calibration's launch file (``registry.io.moveit_calibration``): hand-eye."""
    ROS2_LAUNCH = "ros2-launch"
    """A ROS 2 XML launch of tf2_ros static_transform_publisher (``registry.io.ros2_static``)."""


IMPORT_ONLY: frozenset[FileFormat] = frozenset(
    {FileFormat.EASY_HANDEYE, FileFormat.MOVEIT, FileFormat.ROS2_LAUNCH}
)
"""Formats of other tools, which hold no residuals: read by ``calwatch import`` (unmeasured),
never by ``register`` (which needs measured residuals)."""


def float_text(x: float) -> str:
    """Shortest round-trip text of ``x`` that YAML 1.1 readers (PyYAML) also read as a float.

    ``repr`` gives ``1e-05``; YAML 1.1 needs a dot and a signed exponent (``1.0e-05``).
    """
    text = repr(float(x))
    if "e" in text:
        mantissa, exponent = text.split("e")
        if "." not in mantissa:
            mantissa += ".0"
        if exponent[0] not in "+-":
            exponent = "+" + exponent
        text = f"{mantissa}e{exponent}"
    return text
