"""Analytic textures of planar targets: reflectance as an exact step function of plane coordinates.

A texture is looked up at points ``(x, y)`` (metres) on the target plane z = 0 of the target frame
of :mod:`registry.core.targets`. Edges sit exactly where the board geometry says (no texel
rounding): anti-aliasing is the renderer's job (supersampling). Reflectance is 0 (black) .. 1
(white). The layout of ChArUco and grid boards is read from OpenCV's own board objects, so the
legacy ChArUco pattern and marker placement agree with what the detector expects.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from registry.core.marker_plate import MarkerPlateSpec
from registry.core.targets import (
    ArucoGridSpec,
    ArucoSpec,
    CharucoSpec,
    ChessboardSpec,
    TargetSpec,
    make_board,
    marker_bits,
)

__all__ = [
    "BLACK",
    "NONE",
    "MarkerPlateTexture",
    "PlateTexture",
    "TargetTexture",
    "make_marker_plate_texture",
    "make_plate_texture",
    "make_texture",
]

Arr = NDArray[np.floating[Any]]


NONE = -2
"""Cell code: white (no square, no marker)."""
BLACK = -1
"""Cell code: a black chess square."""


@dataclass(frozen=True, eq=False)
class TargetTexture:
    """A printed planar target: a white plate and one lattice of cells.

    ``extent`` (x0, x1, y0, y1) m is the white plate. The lattice has origin ``origin`` (x, y) m
    and square cells of ``period`` m; ``code`` (ny, nx) int says per cell: ``BLACK`` (a black
    chess square), ``NONE`` (white) or ``k >= 0`` (marker ``k`` of ``bits``, side ``side`` m,
    ``offset`` m in from the cell's corner). ``bits`` (K, C, C) 0/1 marker cells incl. border.
    ``y_up``: the spec's frame has y up (single marker), so y is negated before the lookup.
    ``front_is_minus_z``: the printed side faces -z (boards) or +z (single marker).
    """

    extent: tuple[float, float, float, float]
    origin: tuple[float, float]
    period: float
    code: NDArray[np.int32]
    bits: NDArray[np.uint8] | None = None
    side: float = 0.0
    offset: float = 0.0
    y_up: bool = False
    front_is_minus_z: bool = True
    _padded: NDArray[np.int32] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # A border of NONE cells: clipped indices land on it, no bounds masks needed.
        object.__setattr__(
            self, "_padded", np.pad(self.code.astype(np.int32), 1, constant_values=NONE)
        )

    def inside(self, x: Arr, y: Arr) -> NDArray[np.bool_]:
        """Whether plane points (N,) lie on the plate."""
        y = -y if self.y_up else y
        x0, x1, y0, y1 = self.extent
        return (x >= x0) & (x < x1) & (y >= y0) & (y < y1)

    def reflectance(self, x: Arr, y: Arr) -> Arr:
        """Reflectance (N,) in [0, 1] at plane points x, y (N,) m on the plate."""
        if self.y_up:
            y = -y
        ny, nx = self.code.shape
        inv = 1.0 / self.period
        fx = (x - self.origin[0]) * inv
        fy = (y - self.origin[1]) * inv
        i = np.floor(fx)
        j = np.floor(fy)
        ii = np.clip(i, -1, nx).astype(np.int32) + 1
        jj = np.clip(j, -1, ny).astype(np.int32) + 1
        code = self._padded[jj, ii]
        val: Arr = (code != BLACK).astype(x.dtype)
        if self.bits is not None:
            cells = self.bits.shape[1]
            scale = self.period * cells / self.side
            shift = self.offset * cells / self.side
            cx = (fx - i) * scale - shift
            cy = (fy - j) * scale - shift
            hit = np.flatnonzero((code >= 0) & (cx >= 0) & (cx < cells) & (cy >= 0) & (cy < cells))
            if hit.size:
                k = code[hit]
                val[hit] = self.bits[k, cy[hit].astype(np.int32), cx[hit].astype(np.int32)]
        return val


@dataclass(frozen=True, eq=False)
class PlateTexture:
    """A plain plate (e.g. an object to pick) with dark discs at keypoints.

    ``extent`` (x0, x1, y0, y1) m; ``dots`` (N, 2) m in the plate frame, radius ``dot_m``;
    ``shade`` is the plate reflectance. Visible from both sides.
    """

    extent: tuple[float, float, float, float]
    dots: NDArray[np.float64]
    dot_m: float
    shade: float = 0.7
    front_is_minus_z: bool | None = None
    y_up: bool = False

    def inside(self, x: Arr, y: Arr) -> NDArray[np.bool_]:
        """Whether plane points (N,) lie on the plate."""
        x0, x1, y0, y1 = self.extent
        return (x >= x0) & (x < x1) & (y >= y0) & (y < y1)

    def reflectance(self, x: Arr, y: Arr) -> Arr:
        """Reflectance (N,) at plane points on the plate."""
        val = np.full(x.shape, self.shade)
        for px, py in self.dots:
            val[(x - px) ** 2 + (y - py) ** 2 < self.dot_m**2] = 0.08
        return val


@dataclass(frozen=True, eq=False)
class MarkerPlateTexture:
    """A white plate carrying individual markers (:class:`MarkerPlateSpec`, y up, printed on +z).

    ``extent`` (x0, x1, y0, y1) m in the plate frame; ``centres`` (K, 2) m, ``yaws`` (K,) rad,
    ``bits`` (K, C, C) 0/1 marker cells incl. border, ``side`` m.
    """

    extent: tuple[float, float, float, float]
    centres: NDArray[np.float64]
    yaws: NDArray[np.float64]
    bits: NDArray[np.uint8]
    side: float
    front_is_minus_z: bool = False

    def inside(self, x: Arr, y: Arr) -> NDArray[np.bool_]:
        """Whether plane points (N,) lie on the plate."""
        x0, x1, y0, y1 = self.extent
        return (x >= x0) & (x < x1) & (y >= y0) & (y < y1)

    def reflectance(self, x: Arr, y: Arr) -> Arr:
        """Reflectance (N,) at plane points on the plate: white, markers where they are."""
        val: Arr = np.ones(x.shape, dtype=x.dtype)
        cells = self.bits.shape[1]
        for k in range(len(self.centres)):
            c, s = np.cos(self.yaws[k]), np.sin(self.yaws[k])
            dx, dy = x - self.centres[k, 0], y - self.centres[k, 1]
            # Marker-local coordinates (x right, y up), then cells: column from the left edge,
            # row from the top edge (corners 0 -> 1).
            lx, ly = c * dx + s * dy, -s * dx + c * dy
            col = (lx / self.side + 0.5) * cells
            row = (0.5 - ly / self.side) * cells
            hit = np.flatnonzero((col >= 0) & (col < cells) & (row >= 0) & (row < cells))
            if hit.size:
                val[hit] = self.bits[k, row[hit].astype(np.int32), col[hit].astype(np.int32)]
        return val


def make_marker_plate_texture(spec: MarkerPlateSpec) -> MarkerPlateTexture:
    """The texture of a marker plate, with a white margin of half a marker around the markers."""
    x0, x1, y0, y1 = spec.extent()
    mg = 0.5 * spec.side_m
    return MarkerPlateTexture(
        extent=(x0 - mg, x1 + mg, y0 - mg, y1 + mg),
        centres=np.array([[m.x_m, m.y_m] for m in spec.markers]),
        yaws=np.radians([m.yaw_deg for m in spec.markers]),
        bits=np.stack([marker_bits(spec.dictionary, m) for m in spec.marker_ids]),
        side=spec.side_m,
    )


def make_plate_texture(
    extent: tuple[float, float, float, float], dots: NDArray[np.float64], dot_m: float
) -> PlateTexture:
    """A plain plate with dark keypoint discs (see :class:`PlateTexture`)."""
    return PlateTexture(extent, np.asarray(dots, np.float64).reshape(-1, 2), float(dot_m))


def make_texture(spec: TargetSpec) -> TargetTexture:
    """The analytic texture of a target spec, with a white margin around the pattern."""
    if isinstance(spec, ChessboardSpec):
        sq = spec.square_m
        j, i = np.mgrid[0 : spec.rows + 1, 0 : spec.cols + 1]
        code = np.where((i + j) % 2 == 0, BLACK, NONE).astype(np.int32)
        return TargetTexture(
            extent=(-2 * sq, (spec.cols + 1) * sq, -2 * sq, (spec.rows + 1) * sq),
            origin=(-sq, -sq),
            period=sq,
            code=code,
        )
    if isinstance(spec, CharucoSpec):
        return _charuco_texture(spec)
    if isinstance(spec, ArucoGridSpec):
        p = spec.marker_m + spec.separation_m
        w = spec.cols * p - spec.separation_m
        h = spec.rows * p - spec.separation_m
        mg = max(spec.separation_m, 0.25 * spec.marker_m)
        ids = np.arange(spec.cols * spec.rows, dtype=np.int32).reshape(spec.rows, spec.cols)
        bits = np.stack([marker_bits(spec.dictionary, m) for m in spec.marker_ids])
        return TargetTexture(
            extent=(-mg, w + mg, -mg, h + mg),
            origin=(0.0, 0.0),
            period=p,
            code=ids,
            bits=bits,
            side=spec.marker_m,
        )
    return _single_texture(spec)


def _charuco_texture(spec: CharucoSpec) -> TargetTexture:
    sq = spec.square_m
    board = make_board(spec)
    ids = np.asarray(board.getIds(), dtype=np.int64).ravel()
    code = np.full((spec.squares_y, spec.squares_x), BLACK, dtype=np.int32)
    for k, quad in enumerate(board.getObjPoints()):
        c = np.asarray(quad, np.float64).reshape(4, 3)[:, :2].mean(axis=0)
        code[int(c[1] // sq), int(c[0] // sq)] = k
    bits = np.stack([marker_bits(spec.dictionary, int(m)) for m in ids])
    mg = 0.5 * sq
    return TargetTexture(
        extent=(-mg, spec.squares_x * sq + mg, -mg, spec.squares_y * sq + mg),
        origin=(0.0, 0.0),
        period=sq,
        code=code,
        bits=bits,
        side=spec.marker_m,
        offset=(sq - spec.marker_m) / 2,
    )


def _single_texture(spec: ArucoSpec) -> TargetTexture:
    s = spec.side_m
    mg = 0.3 * s
    return TargetTexture(
        extent=(-s / 2 - mg, s / 2 + mg, -s / 2 - mg, s / 2 + mg),
        origin=(-s / 2, -s / 2),
        period=2 * s,
        code=np.zeros((1, 1), dtype=np.int32),
        bits=marker_bits(spec.dictionary, spec.marker_id)[None],
        side=s,
        y_up=True,
        front_is_minus_z=False,
    )
