"""The second renderer's ChArUco board: its layout derived here from the rules, not from
OpenCV's board object (a test checks the two agree, legacy pattern included).

Board frame (OpenCV's, and :mod:`registry.core.targets`'): origin at the outer top-left corner
of the squares, x right, y down, the printed face towards -z. ``squares_x`` x ``squares_y``
squares of ``square_m``; the square in row r, column c is black when ``(r + c) % 2 == 0``, except
for the legacy pattern (OpenCV < 4.6) with an even ``squares_y``, where it is black when
``(r + c) % 2 == 1``. Every white square holds one marker of side ``marker_m``, centred, ids
0, 1, ... in row-major order of the white squares; the marker's cell row 0 is its top (small
y) edge. Inner corner ``j * (squares_x - 1) + i`` is at ``((i + 1) * square_m, (j + 1) *
square_m)``. Around the squares a white margin ``margin_m`` wide; outside it, no board.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from registry.core.targets import CharucoSpec, marker_bits

__all__ = ["Board"]

Arr = NDArray[np.floating]


@dataclass(frozen=True, eq=False)
class Board:
    """A ChArUco board; :meth:`albedo` is its printed reflectance, exact at every point."""

    spec: CharucoSpec
    margin_m: float = 0.01
    black: float = 0.04
    white: float = 0.86
    _cells: NDArray[np.uint8] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        s = self.spec
        bits0 = marker_bits(s.dictionary, 0)
        n = bits0.shape[0]
        cells = np.zeros((s.squares_y, s.squares_x, n, n), np.uint8)  # black squares: 0
        k = 0
        for r in range(s.squares_y):
            for c in range(s.squares_x):
                if not self.is_black(r, c):
                    cells[r, c] = marker_bits(s.dictionary, k)
                    k += 1
        object.__setattr__(self, "_cells", cells)

    @property
    def cells_per_marker(self) -> int:
        """Marker side in cells, its black border included."""
        return int(self._cells.shape[2])

    def is_black(self, r: int, c: int) -> bool:
        """Whether square (row r, column c) is a black chess square."""
        flip = self.spec.legacy and self.spec.squares_y % 2 == 0
        return ((r + c) % 2 == 0) != flip

    def corners(self) -> NDArray[np.float64]:
        """Inner corners (n, 3) m in the board frame, by id."""
        s = self.spec
        j, i = np.mgrid[1 : s.squares_y, 1 : s.squares_x]
        P = np.zeros(((s.squares_x - 1) * (s.squares_y - 1), 3))
        P[:, 0] = i.ravel() * s.square_m
        P[:, 1] = j.ravel() * s.square_m
        return P

    def extent(self) -> tuple[float, float, float, float]:
        """(x0, x1, y0, y1) m of the plate, margin included."""
        s, m = self.spec, self.margin_m
        return (-m, s.squares_x * s.square_m + m, -m, s.squares_y * s.square_m + m)

    def albedo(self, x: Arr, y: Arr) -> tuple[Arr, NDArray[np.bool_]]:
        """Reflectance at board points ``x, y`` (same shapes, m); whether they are on the plate."""
        s = self.spec
        x0, x1, y0, y1 = self.extent()
        on = (x >= x0) & (x < x1) & (y >= y0) & (y < y1)
        fc = x / s.square_m
        fr = y / s.square_m
        c = np.floor(fc)
        r = np.floor(fr)
        in_sq = (c >= 0) & (c < s.squares_x) & (r >= 0) & (r < s.squares_y)
        ci = np.clip(c, 0, s.squares_x - 1).astype(np.intp)
        ri = np.clip(r, 0, s.squares_y - 1).astype(np.intp)
        n = self.cells_per_marker
        off = (s.square_m - s.marker_m) / 2
        a = ((fc - c) * s.square_m - off) * (n / s.marker_m)  # marker cell column (float)
        b = ((fr - r) * s.square_m - off) * (n / s.marker_m)
        in_mk = (a >= 0) & (a < n) & (b >= 0) & (b < n)
        ai = np.clip(a, 0, n - 1).astype(np.intp)
        bi = np.clip(b, 0, n - 1).astype(np.intp)
        black_sq = ((ri + ci) % 2 == 0) != (s.legacy and s.squares_y % 2 == 0)
        bit = self._cells[ri, ci, bi, ai]
        white = np.where(in_sq, np.where(black_sq, False, ~in_mk | (bit > 0)), True)
        val = np.where(white, self.white, self.black).astype(x.dtype)
        return val, on
