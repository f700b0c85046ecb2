"""A plate of individual ArUco markers at known poses: the spec string and its geometry.

Spec (lengths in metres, yaw in degrees)::

    markerplate:DICT:SIDE_M:ID@X,Y[,YAW_DEG];ID@X,Y[,YAW_DEG];...

e.g. ``markerplate:DICT_5X5_250:0.04:3@-0.06,0.05;4@0.06,0.05;5@0,-0.05,90``: markers 3, 4 and 5
of side 0.04 m (outer side of the black border) on one flat plate.

Plate frame (``fid``): the single marker's convention (OpenCV ``SOLVEPNP_IPPE_SQUARE``): x right,
**y up**, z out of the printed face towards the viewer, origin wherever the integrator measured
the positions from (typically the plate centre). Marker ``ID`` has its centre at ``(X, Y, 0)`` and
is turned by ``YAW_DEG`` about +z (counter-clockwise as seen by the viewer; 0: the marker's top
edge along +x); its corners TL, TR, BR, BL are those of the single marker frame, turned and moved.
A plate with one marker at ``0,0`` is the single-marker fiducial; only coplanar plates are
described (markers on one flat plate, as printed or milled).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from registry.core.targets import aruco_dictionary
from registry.errors import InvalidTargetSpec

__all__ = ["MarkerPlateSpec", "PlateMarker", "parse_marker_plate"]

FORM = "markerplate:DICT:SIDE_M:ID@X,Y[,YAW_DEG];ID@X,Y[,YAW_DEG];..."
_ENTRY = re.compile(r"^\s*(\d+)\s*@\s*([^,]+),([^,]+)(?:,([^,]+))?\s*$")


@dataclass(frozen=True)
class PlateMarker:
    """Marker ``marker_id`` centred at ``(x_m, y_m)`` on the plate, turned by ``yaw_deg``."""

    marker_id: int
    x_m: float
    y_m: float
    yaw_deg: float = 0.0

    def to_string(self) -> str:
        """The spec entry ``ID@X,Y[,YAW_DEG]``."""
        out = f"{self.marker_id}@{self.x_m!r},{self.y_m!r}"
        return out + (f",{self.yaw_deg!r}" if self.yaw_deg else "")


@dataclass(frozen=True)
class MarkerPlateSpec:
    """Markers of ``dictionary``, each of side ``side_m``, at known places on one plate."""

    dictionary: str
    side_m: float
    markers: tuple[PlateMarker, ...]

    def __post_init__(self) -> None:
        s = self.to_string()
        cap = int(aruco_dictionary(self.dictionary).bytesList.shape[0])
        if not (math.isfinite(self.side_m) and 0.0 < self.side_m < 10.0):
            raise InvalidTargetSpec(s, f"marker side must be 0 < side < 10 m, got {self.side_m}")
        if len(self.markers) < 2:
            raise InvalidTargetSpec(s, "a marker plate needs at least 2 markers; use aruco:...")
        ids = [m.marker_id for m in self.markers]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise InvalidTargetSpec(s, f"marker id(s) {dup} listed twice: ids must be unique")
        for m in self.markers:
            if not 0 <= m.marker_id < cap:
                raise InvalidTargetSpec(
                    s, f"marker id {m.marker_id} is not in {self.dictionary} (0..{cap - 1})"
                )
            if not all(math.isfinite(v) and abs(v) < 10.0 for v in (m.x_m, m.y_m)):
                raise InvalidTargetSpec(
                    s, f"marker {m.marker_id}: position must be finite metres within 10 m"
                )
            if not math.isfinite(m.yaw_deg):
                raise InvalidTargetSpec(s, f"marker {m.marker_id}: yaw must be finite degrees")
        xy = np.array([[m.x_m, m.y_m] for m in self.markers])
        for i in range(len(xy)):
            for j in range(i + 1, len(xy)):
                # Two squares of side s whose centres are closer than s always overlap.
                if float(np.linalg.norm(xy[i] - xy[j])) < self.side_m:
                    raise InvalidTargetSpec(
                        s,
                        f"markers {ids[i]} and {ids[j]} overlap (centres "
                        f"{np.linalg.norm(xy[i] - xy[j]):.4g} m apart, side {self.side_m} m)",
                    )

    def to_string(self) -> str:
        """The spec string this parses from."""
        entries = ";".join(m.to_string() for m in self.markers)
        return f"markerplate:{self.dictionary}:{self.side_m!r}:{entries}"

    @property
    def marker_ids(self) -> list[int]:
        """Marker ids in spec order."""
        return [m.marker_id for m in self.markers]

    def marker_corners(self) -> NDArray[np.float64]:
        """Corners (K, 4, 3) m in the plate frame: TL, TR, BR, BL of each marker, spec order."""
        h = self.side_m / 2.0
        quad = np.array([[-h, h], [h, h], [h, -h], [-h, -h]])
        out = np.zeros((len(self.markers), 4, 3))
        for k, m in enumerate(self.markers):
            c, s = math.cos(math.radians(m.yaw_deg)), math.sin(math.radians(m.yaw_deg))
            R = np.array([[c, -s], [s, c]])
            out[k, :, :2] = quad @ R.T + np.array([m.x_m, m.y_m])
        return out

    def extent(self) -> tuple[float, float, float, float]:
        """``(x0, x1, y0, y1)`` m: the markers' bounding box in the plate frame."""
        C = self.marker_corners().reshape(-1, 3)
        return (
            float(C[:, 0].min()),
            float(C[:, 0].max()),
            float(C[:, 1].min()),
            float(C[:, 1].max()),
        )


def _number(spec: str, what: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise InvalidTargetSpec(spec, f"{what} must be a number, got {text.strip()!r}") from None


def parse_marker_plate(spec: str) -> MarkerPlateSpec:
    """Parse ``markerplate:...`` (module docstring); raises :class:`InvalidTargetSpec`."""
    parts = spec.strip().split(":", 3)
    if len(parts) != 4 or parts[0].lower() != "markerplate" or not parts[3].strip():
        raise InvalidTargetSpec(spec, f"expected {FORM}")
    aruco_dictionary(parts[1])
    side = _number(spec, "marker side", parts[2])
    markers = []
    for entry in parts[3].split(";"):
        if not entry.strip():
            continue
        m = _ENTRY.match(entry)
        if not m:
            raise InvalidTargetSpec(
                spec, f"marker entry {entry.strip()!r}: expected ID@X,Y or ID@X,Y,YAW_DEG"
            )
        yaw = _number(spec, "yaw", m.group(4)) if m.group(4) is not None else 0.0
        markers.append(
            PlateMarker(
                int(m.group(1)),
                _number(spec, "marker x", m.group(2)),
                _number(spec, "marker y", m.group(3)),
                yaw,
            )
        )
    return MarkerPlateSpec(parts[1], side, tuple(markers))
