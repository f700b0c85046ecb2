"""Analytic textures of planar targets: reflectance as an exact step function of plane coordinates.

A texture is looked up at points ``(x, y)`` (metres) on the target plane z = 0 of the target frame
of :mod:`registry.core.targets`. Edges sit exactly where the board geometry says (no texel
rounding): anti-aliasing is the renderer's job (supersampling). Reflectance is 0 (black) .. 1
(white). The layout of ChArUco and grid boards is read from OpenCV's own board objects, so the
legacy ChArUco pattern and marker placement agree with what the detector expects.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from registry.core.targets import (
    ArucoGridSpec,
    ArucoSpec,
    CharucoSpec,
    ChessboardSpec,
    TargetSpec,
    make_board,
    marker_bits,
)

__all__ = ["PlateTexture", "TargetTexture", "make_plate_texture", "make_texture"]

Arr = NDArray[np.floating[Any]]


@dataclass(frozen=True, eq=False)
class TargetTexture:
    """A printed planar target: white plate, optional chess squares, optional marker lattice.

    ``extent`` (x0, x1, y0, y1) m is the white plate. Squares: origin ``sq_origin`` (x, y) m,
    side ``sq_m``, ``sq_black`` (ny, nx) bool. Markers on a lattice: origin ``mk_origin``, period
    ``mk_period`` m, offset ``mk_offset`` m of the marker inside its cell, side ``mk_side`` m,
    ``mk_index`` (ny, nx) int (-1: none), ``mk_bits`` (K, C, C) 0/1 cells incl. border.
    ``y_up``: the spec's frame has y up (single marker), so y is negated before the lookup.
    ``front_is_minus_z``: the printed side faces -z (boards) or +z (single marker).
    """

    extent: tuple[float, float, float, float]
    sq_origin: tuple[float, float] = (0.0, 0.0)
    sq_m: float = 0.0
    sq_black: NDArray[np.bool_] | None = None
    mk_origin: tuple[float, float] = (0.0, 0.0)
    mk_period: float = 0.0
    mk_offset: float = 0.0
    mk_side: float = 0.0
    mk_index: NDArray[np.int64] | None = None
    mk_bits: NDArray[np.uint8] | None = None
    y_up: bool = False
    front_is_minus_z: bool = True

    def inside(self, x: Arr, y: Arr) -> NDArray[np.bool_]:
        """Whether plane points (N,) lie on the plate."""
        y = -y if self.y_up else y
        x0, x1, y0, y1 = self.extent
        return (x >= x0) & (x < x1) & (y >= y0) & (y < y1)

    def reflectance(self, x: Arr, y: Arr) -> Arr:
        """Reflectance (N,) in [0, 1] at plane points x, y (N,) m on the plate."""
        if self.y_up:
            y = -y
        val = np.ones(x.shape, dtype=x.dtype)
        if self.sq_black is not None:
            ny, nx = self.sq_black.shape
            i = np.floor((x - self.sq_origin[0]) / self.sq_m).astype(np.int32)
            j = np.floor((y - self.sq_origin[1]) / self.sq_m).astype(np.int32)
            ok = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
            black = ok & self.sq_black[np.clip(j, 0, ny - 1), np.clip(i, 0, nx - 1)]
            val[black] = 0.0
        if self.mk_index is not None and self.mk_bits is not None:
            ny, nx = self.mk_index.shape
            cells = self.mk_bits.shape[1]
            lx = x - self.mk_origin[0]
            ly = y - self.mk_origin[1]
            i = np.floor(lx / self.mk_period).astype(np.int32)
            j = np.floor(ly / self.mk_period).astype(np.int32)
            ok = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
            k = np.where(ok, self.mk_index[np.clip(j, 0, ny - 1), np.clip(i, 0, nx - 1)], -1)
            cx = (lx - i * self.mk_period - self.mk_offset) * (cells / self.mk_side)
            cy = (ly - j * self.mk_period - self.mk_offset) * (cells / self.mk_side)
            hit = (k >= 0) & (cx >= 0) & (cx < cells) & (cy >= 0) & (cy < cells)
            ci = np.clip(np.floor(cx).astype(np.int32), 0, cells - 1)
            cj = np.clip(np.floor(cy).astype(np.int32), 0, cells - 1)
            bits = self.mk_bits[np.clip(k, 0, None), cj, ci]
            val = np.where(hit, bits.astype(x.dtype), val)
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
        return TargetTexture(
            extent=(-2 * sq, (spec.cols + 1) * sq, -2 * sq, (spec.rows + 1) * sq),
            sq_origin=(-sq, -sq),
            sq_m=sq,
            sq_black=(i + j) % 2 == 0,
        )
    if isinstance(spec, CharucoSpec):
        return _charuco_texture(spec)
    if isinstance(spec, ArucoGridSpec):
        p = spec.marker_m + spec.separation_m
        w = spec.cols * p - spec.separation_m
        h = spec.rows * p - spec.separation_m
        mg = max(spec.separation_m, 0.25 * spec.marker_m)
        ids = np.arange(spec.cols * spec.rows, dtype=np.int64).reshape(spec.rows, spec.cols)
        bits = np.stack([marker_bits(spec.dictionary, m) for m in spec.marker_ids])
        return TargetTexture(
            extent=(-mg, w + mg, -mg, h + mg),
            mk_period=p,
            mk_side=spec.marker_m,
            mk_index=ids,
            mk_bits=bits,
        )
    return _single_texture(spec)


def _charuco_texture(spec: CharucoSpec) -> TargetTexture:
    sq = spec.square_m
    board = make_board(spec)
    ids = np.asarray(board.getIds(), dtype=np.int64).ravel()
    index = np.full((spec.squares_y, spec.squares_x), -1, dtype=np.int64)
    for k, quad in enumerate(board.getObjPoints()):
        c = np.asarray(quad, np.float64).reshape(4, 2 + 1)[:, :2].mean(axis=0)
        index[int(c[1] // sq), int(c[0] // sq)] = k
    bits = np.stack([marker_bits(spec.dictionary, int(m)) for m in ids])
    mg = 0.5 * sq
    return TargetTexture(
        extent=(-mg, spec.squares_x * sq + mg, -mg, spec.squares_y * sq + mg),
        sq_origin=(0.0, 0.0),
        sq_m=sq,
        sq_black=index < 0,
        mk_period=sq,
        mk_offset=(sq - spec.marker_m) / 2,
        mk_side=spec.marker_m,
        mk_index=index,
        mk_bits=bits,
    )


def _single_texture(spec: ArucoSpec) -> TargetTexture:
    s = spec.side_m
    mg = 0.3 * s
    return TargetTexture(
        extent=(-s / 2 - mg, s / 2 + mg, -s / 2 - mg, s / 2 + mg),
        mk_origin=(-s / 2, -s / 2),
        mk_period=2 * s,
        mk_side=s,
        mk_index=np.zeros((1, 1), dtype=np.int64),
        mk_bits=marker_bits(spec.dictionary, spec.marker_id)[None],
        y_up=True,
        front_is_minus_z=False,
    )
