"""The colours of a pick's overlay, one palette for every place that draws one.

The MCAP file's ``foxglove.ImageAnnotations`` (what Foxglove shows over the frame) and
``calwatch review export``'s ``overlay.png`` use these, so a keypoint is the same colour in
both. Colours are RGB in 0..1 (Foxglove's ``Color``); :func:`bgr` gives OpenCV's 8-bit BGR.

- detected keypoints (``uv_px``): green, filled dots;
- model points (``P_obj``) reprojected under the recorded pose and intrinsics: magenta rings;
- the object axes: x red, y green, z blue (the ROS/Foxglove convention), lines.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

__all__ = ["LEGEND", "Palette", "Swatch", "bgr"]


@dataclass(frozen=True)
class Swatch:
    """One colour and what it marks (``label``: the legend's text)."""

    rgb: tuple[float, float, float]
    label: str


class Palette(Enum):
    """Every colour an overlay uses."""

    KEYPOINT = Swatch((0.1, 0.9, 0.2), "detected keypoint")
    MODEL_POINT = Swatch((0.9, 0.1, 0.9), "model point, reprojected")
    AXIS_X = Swatch((1.0, 0.0, 0.0), "object x axis")
    AXIS_Y = Swatch((0.0, 1.0, 0.0), "object y axis")
    AXIS_Z = Swatch((0.0, 0.0, 1.0), "object z axis")


LEGEND: tuple[Palette, ...] = tuple(Palette)


def bgr(p: Palette) -> tuple[int, int, int]:
    """OpenCV's 8-bit BGR of ``p``."""
    r, g, b = (round(255 * c) for c in p.value.rgb)
    return (b, g, r)
