"""Calibration targets: spec strings, board geometry in the target frame, OpenCV 5 board objects.

Spec strings (lengths in metres)::

    chessboard:COLSxROWS:SQUARE_M                          COLS x ROWS inner corners
    charuco:SQUARESXxSQUARESY:SQUARE_M:MARKER_M:DICT[:legacy]
    aruco:DICT:ID:SIDE_M                                   one marker (a fiducial)
    arucogrid:DICT:COLSxROWS:MARKER_M:SEP_M[:FIRST_ID]     a grid board of COLS x ROWS markers

e.g. ``chessboard:9x6:0.025``, ``charuco:5x7:0.04:0.02:DICT_6X6_250``,
``aruco:DICT_5X5_250:7:0.100``, ``arucogrid:DICT_6X6_250:5x7:0.04:0.01``.

Target frames (``target``; all points on the plane z = 0, z pointing *into* the board, away from
a viewer who reads the printed board, except the single marker):

- chessboard: origin at the first inner corner (the one next to the black outer corner square),
  x along the COLS corners, y along the ROWS corners (x right, y down on the printed board). The
  board has (COLS+1) x (ROWS+1) squares; the outer square at the origin side is black. Corner id
  ``j * COLS + i`` sits at ``(i * SQUARE_M, j * SQUARE_M, 0)`` (OpenCV's ``calibrateCamera`` order).
- charuco: OpenCV's board frame: origin at the top-left outer corner of the board, x right, y down;
  corner ids as ``CharucoBoard.getChessboardCorners()`` (inner corners, x fastest).
  ``legacy`` selects ``setLegacyPattern(True)`` (pre-4.6 layout; matters for an even SQUARESY).
- arucogrid: OpenCV's ``GridBoard`` frame: origin at the top-left corner of the first marker,
  x right, y down; corner id ``4 * marker_id + k`` with k the marker corner (TL, TR, BR, BL).
- aruco (single marker): OpenCV's single-marker frame (``SOLVEPNP_IPPE_SQUARE``): origin at the
  marker centre, x right, **y up**, z out of the marker face towards the viewer; corner ids 0..3
  = TL, TR, BR, BL at ``(-s/2, s/2)``, ``(s/2, s/2)``, ``(s/2, -s/2)``, ``(-s/2, -s/2)``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from registry.errors import InvalidTargetSpec

__all__ = [
    "ArucoGridSpec",
    "ArucoSpec",
    "CharucoSpec",
    "ChessboardSpec",
    "TargetKind",
    "TargetSpec",
    "aruco_dictionary",
    "make_board",
    "marker_bits",
    "parse_target_spec",
]

_SIZE = re.compile(r"^(\d+)x(\d+)$")


class TargetKind(StrEnum):
    """The kinds of planar calibration target."""

    CHESSBOARD = "chessboard"
    CHARUCO = "charuco"
    ARUCO = "aruco"
    ARUCOGRID = "arucogrid"


def aruco_dictionary(name: str) -> Any:
    """The predefined OpenCV ArUco dictionary named ``name`` (e.g. ``DICT_6X6_250``)."""
    if not name.startswith("DICT_") or not hasattr(cv2.aruco, name):
        raise InvalidTargetSpec(name, "unknown ArUco dictionary (expected e.g. DICT_6X6_250)")
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def marker_bits(dictionary: str, marker_id: int) -> NDArray[np.uint8]:
    """Cells of marker ``marker_id`` incl. its 1-cell black border: (S+2, S+2), 0 black, 1 white.

    Row 0 is the marker's top edge (its corners 0 -> 1), column 0 its left edge.
    """
    d = aruco_dictionary(dictionary)
    size = int(d.markerSize) + 2
    img = cv2.aruco.generateImageMarker(d, int(marker_id), size, borderBits=1)
    return (np.asarray(img) > 127).astype(np.uint8)


def _dict_capacity(name: str) -> int:
    return int(aruco_dictionary(name).bytesList.shape[0])


def _fmt(x: float) -> str:
    return repr(float(x)) if not float(x).is_integer() else f"{float(x):.1f}"


def _check_len(spec: str, what: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise InvalidTargetSpec(spec, f"{what} must be a positive length in metres, got {value}")
    return value


@dataclass(frozen=True)
class ChessboardSpec:
    """A chessboard with ``cols`` x ``rows`` inner corners of ``square_m`` metres."""

    cols: int
    rows: int
    square_m: float

    kind = TargetKind.CHESSBOARD

    def __post_init__(self) -> None:
        if self.cols < 2 or self.rows < 2:
            raise InvalidTargetSpec(self.to_string(), "needs at least 2x2 inner corners")
        _check_len(self.to_string(), "square size", self.square_m)

    def to_string(self) -> str:
        """The spec string this parses from."""
        return f"chessboard:{self.cols}x{self.rows}:{_fmt(self.square_m)}"

    @property
    def n_corners(self) -> int:
        """Number of detectable corners."""
        return self.cols * self.rows

    def object_points(self) -> NDArray[np.float64]:
        """Inner corners in the target frame, (cols*rows, 3) m, ordered by id."""
        j, i = np.mgrid[0 : self.rows, 0 : self.cols]
        P = np.zeros((self.rows * self.cols, 3))
        P[:, 0] = i.ravel() * self.square_m
        P[:, 1] = j.ravel() * self.square_m
        return P

    @property
    def order_ambiguous(self) -> bool:
        """True when a 180° turn maps the printed board onto itself (even squares sum).

        Then no detector can tell corner 0 from the last corner; with an odd x even square
        count the colour of the corner square settles it (see ``registry.core.detect``).
        """
        return (self.cols + 1 + self.rows + 1) % 2 == 0


@dataclass(frozen=True)
class CharucoSpec:
    """A ChArUco board of ``squares_x`` x ``squares_y`` squares (OpenCV 5 layout)."""

    squares_x: int
    squares_y: int
    square_m: float
    marker_m: float
    dictionary: str
    legacy: bool = False

    kind = TargetKind.CHARUCO

    def __post_init__(self) -> None:
        s = self.to_string()
        if self.squares_x < 2 or self.squares_y < 2:
            raise InvalidTargetSpec(s, "needs at least 2x2 squares")
        _check_len(s, "square size", self.square_m)
        _check_len(s, "marker size", self.marker_m)
        if self.marker_m >= self.square_m:
            raise InvalidTargetSpec(s, "marker size must be smaller than the square size")
        n_markers = (self.squares_x * self.squares_y) // 2
        if n_markers > _dict_capacity(self.dictionary):
            raise InvalidTargetSpec(s, f"{self.dictionary} has too few markers for {n_markers}")

    def to_string(self) -> str:
        """The spec string this parses from."""
        out = (
            f"charuco:{self.squares_x}x{self.squares_y}:{_fmt(self.square_m)}:"
            f"{_fmt(self.marker_m)}:{self.dictionary}"
        )
        return out + (":legacy" if self.legacy else "")

    @property
    def n_corners(self) -> int:
        """Number of ChArUco (inner chessboard) corners."""
        return (self.squares_x - 1) * (self.squares_y - 1)

    def object_points(self) -> NDArray[np.float64]:
        """ChArUco corners in the target frame, (n_corners, 3) m, ordered by id (float64)."""
        j, i = np.mgrid[1 : self.squares_y, 1 : self.squares_x]
        P = np.zeros((self.n_corners, 3))
        P[:, 0] = i.ravel() * self.square_m
        P[:, 1] = j.ravel() * self.square_m
        return P


@dataclass(frozen=True)
class ArucoSpec:
    """One ArUco marker ``marker_id`` of side ``side_m`` (black border included)."""

    dictionary: str
    marker_id: int
    side_m: float

    kind = TargetKind.ARUCO

    def __post_init__(self) -> None:
        s = self.to_string()
        _check_len(s, "marker side", self.side_m)
        cap = _dict_capacity(self.dictionary)
        if not 0 <= self.marker_id < cap:
            raise InvalidTargetSpec(s, f"marker id must be in 0..{cap - 1} for {self.dictionary}")

    def to_string(self) -> str:
        """The spec string this parses from."""
        return f"aruco:{self.dictionary}:{self.marker_id}:{_fmt(self.side_m)}"

    @property
    def n_corners(self) -> int:
        """Four marker corners."""
        return 4

    def object_points(self) -> NDArray[np.float64]:
        """Marker corners TL, TR, BR, BL in the marker frame (centre, y up), (4, 3) m."""
        h = self.side_m / 2
        return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


@dataclass(frozen=True)
class ArucoGridSpec:
    """A grid board of ``cols`` x ``rows`` markers, ids from ``first_id`` row by row."""

    dictionary: str
    cols: int
    rows: int
    marker_m: float
    separation_m: float
    first_id: int = 0

    kind = TargetKind.ARUCOGRID

    def __post_init__(self) -> None:
        s = self.to_string()
        if self.cols < 1 or self.rows < 1 or self.cols * self.rows < 2:
            raise InvalidTargetSpec(s, "needs at least 2 markers")
        _check_len(s, "marker size", self.marker_m)
        _check_len(s, "marker separation", self.separation_m)
        cap = _dict_capacity(self.dictionary)
        if self.first_id < 0 or self.first_id + self.cols * self.rows > cap:
            raise InvalidTargetSpec(s, f"marker ids exceed {self.dictionary} (0..{cap - 1})")

    def to_string(self) -> str:
        """The spec string this parses from."""
        out = (
            f"arucogrid:{self.dictionary}:{self.cols}x{self.rows}:{_fmt(self.marker_m)}:"
            f"{_fmt(self.separation_m)}"
        )
        return out + (f":{self.first_id}" if self.first_id else "")

    @property
    def n_corners(self) -> int:
        """Four corners per marker."""
        return 4 * self.cols * self.rows

    @property
    def marker_ids(self) -> list[int]:
        """Marker ids row by row."""
        return list(range(self.first_id, self.first_id + self.cols * self.rows))

    def object_points(self) -> NDArray[np.float64]:
        """Marker corners (TL, TR, BR, BL per marker, row by row), (4*cols*rows, 3) m.

        The corner with id ``4 * marker_id + k`` is row ``4 * (marker_id - first_id) + k``.
        """
        p = self.marker_m + self.separation_m
        m = self.marker_m
        quad = np.array([[0, 0], [m, 0], [m, m], [0, m]])
        out = []
        for r in range(self.rows):
            for c in range(self.cols):
                xy = quad + np.array([c * p, r * p])
                out.append(np.column_stack([xy, np.zeros(4)]))
        return np.vstack(out)


TargetSpec = ChessboardSpec | CharucoSpec | ArucoSpec | ArucoGridSpec
"""Any calibration target spec (a frozen dataclass with ``kind`` and ``to_string()``)."""


def _int(spec: str, what: str, text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise InvalidTargetSpec(spec, f"{what} must be an integer, got {text!r}") from None


def _float(spec: str, what: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InvalidTargetSpec(spec, f"{what} must be a length in metres, got {text!r}") from None
    return _check_len(spec, what, value)


def _size(spec: str, what: str, text: str) -> tuple[int, int]:
    m = _SIZE.match(text)
    if not m:
        raise InvalidTargetSpec(spec, f"{what} must look like 9x6, got {text!r}")
    return int(m.group(1)), int(m.group(2))


_FORMS = {
    "chessboard": "chessboard:COLSxROWS:SQUARE_M",
    "charuco": "charuco:SQUARESXxSQUARESY:SQUARE_M:MARKER_M:DICT[:legacy]",
    "aruco": "aruco:DICT:ID:SIDE_M",
    "arucogrid": "arucogrid:DICT:COLSxROWS:MARKER_M:SEP_M[:FIRST_ID]",
}


def parse_target_spec(spec: str) -> TargetSpec:
    """Parse a target spec string (see the module docstring); raises InvalidTargetSpec."""
    if not isinstance(spec, str):
        raise InvalidTargetSpec(repr(spec), "a target spec must be a string")
    parts = spec.strip().split(":")
    kind = parts[0].lower()
    n = len(parts)
    if kind not in _FORMS:
        raise InvalidTargetSpec(
            spec, "unknown target kind; expected one of " + ", ".join(_FORMS.values())
        )
    expected = f"expected {_FORMS[kind]}"
    if kind == "chessboard":
        if n != 3:
            raise InvalidTargetSpec(spec, expected)
        cols, rows = _size(spec, "inner corner count", parts[1])
        return ChessboardSpec(cols, rows, _float(spec, "square size", parts[2]))
    if kind == "charuco":
        if n not in (5, 6) or (n == 6 and parts[5].lower() != "legacy"):
            raise InvalidTargetSpec(spec, expected)
        sx, sy = _size(spec, "square count", parts[1])
        aruco_dictionary(parts[4])
        return CharucoSpec(
            sx,
            sy,
            _float(spec, "square size", parts[2]),
            _float(spec, "marker size", parts[3]),
            parts[4],
            legacy=n == 6,
        )
    if kind == "aruco":
        if n != 4:
            raise InvalidTargetSpec(spec, expected)
        aruco_dictionary(parts[1])
        return ArucoSpec(
            parts[1], _int(spec, "marker id", parts[2]), _float(spec, "marker side", parts[3])
        )
    if n not in (5, 6):
        raise InvalidTargetSpec(spec, expected)
    aruco_dictionary(parts[1])
    cols, rows = _size(spec, "marker count", parts[2])
    first = _int(spec, "first marker id", parts[5]) if n == 6 else 0
    return ArucoGridSpec(
        parts[1],
        cols,
        rows,
        _float(spec, "marker size", parts[3]),
        _float(spec, "marker separation", parts[4]),
        first,
    )


def make_board(spec: CharucoSpec | ArucoGridSpec) -> Any:
    """The OpenCV 5 board object (``cv2.aruco.CharucoBoard`` or ``cv2.aruco.GridBoard``)."""
    d = aruco_dictionary(spec.dictionary)
    if isinstance(spec, CharucoSpec):
        board = cv2.aruco.CharucoBoard(
            (spec.squares_x, spec.squares_y), spec.square_m, spec.marker_m, d
        )
        board.setLegacyPattern(spec.legacy)
        return board
    ids = np.array(spec.marker_ids, dtype=np.int32)
    return cv2.aruco.GridBoard((spec.cols, spec.rows), spec.marker_m, spec.separation_m, d, ids)
