"""Names of the interchange formats and the float text every writer uses."""

from __future__ import annotations

from enum import StrEnum

__all__ = ["FileFormat", "float_text"]


class FileFormat(StrEnum):
    CALWATCH_JSON = "calwatch-json"
    CAMERA_INFO = "camera-info"
    OPENCV = "opencv"
    OPENCV_JSON = "opencv-json"
    TF = "tf"
    POSE = "pose"
    """One robot pose row in a stated pose format (``registry.io.poses``): hand-eye, grasp."""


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
