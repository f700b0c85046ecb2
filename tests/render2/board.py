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

A chessboard spec (``COLS x ROWS`` inner corners) is drawn as ``(COLS + 1) x (ROWS + 1)`` squares
without markers, its frame's origin on the first inner corner (one square in from the outer
corner), the outer square at the origin black (:mod:`registry.core.targets`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from registry.core.targets import CharucoSpec, ChessboardSpec, marker_bits

__all__ = ["Board"]

Arr = NDArray[np.floating]


@dataclass(frozen=True, eq=False)
class Board:
    """A ChArUco board; :meth:`albedo` is its printed reflectance, exact at every point."""

    spec: CharucoSpec | ChessboardSpec
    margin_m: float = 0.01
    black: float = 0.04
    white: float = 0.86
    _cells: NDArray[np.uint8] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        s = self.spec
        if isinstance(s, ChessboardSpec):  # no markers: every white square is plain white
            cells = np.ones((s.rows + 1, s.cols + 1, 1, 1), np.uint8)
            object.__setattr__(self, "_cells", cells)
            return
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
    def _layout(self) -> tuple[int, int, float, float, bool, float]:
        """(squares x, squares y, square m, marker m, flipped colours, frame offset m)."""
        s = self.spec
        if isinstance(s, ChessboardSpec):
            return s.cols + 1, s.rows + 1, s.square_m, s.square_m, False, s.square_m
        flip = s.legacy and s.squares_y % 2 == 0
        return s.squares_x, s.squares_y, s.square_m, s.marker_m, flip, 0.0

    @property
    def cells_per_marker(self) -> int:
        """Marker side in cells, its black border included."""
        return int(self._cells.shape[2])

    def is_black(self, r: int, c: int) -> bool:
        """Whether square (row r, column c) is a black chess square."""
        return ((r + c) % 2 == 0) != self._layout[4]

    def corners(self) -> NDArray[np.float64]:
        """Inner corners (n, 3) m in the board frame, by id."""
        sx, sy, sq, _, _, o = self._layout
        j, i = np.mgrid[1:sy, 1:sx]
        P = np.zeros(((sx - 1) * (sy - 1), 3))
        P[:, 0] = i.ravel() * sq - o
        P[:, 1] = j.ravel() * sq - o
        return P

    def extent(self) -> tuple[float, float, float, float]:
        """(x0, x1, y0, y1) m of the plate, margin included."""
        sx, sy, sq, _, _, o = self._layout
        m = self.margin_m
        return (-m - o, sx * sq + m - o, -m - o, sy * sq + m - o)

    def albedo(self, x: Arr, y: Arr) -> tuple[Arr, NDArray[np.bool_]]:
        """Reflectance at board points ``x, y`` (same shapes, m); whether they are on the plate."""
        sx, sy, sq, mk, flip, o = self._layout
        x0, x1, y0, y1 = self.extent()
        on = (x >= x0) & (x < x1) & (y >= y0) & (y < y1)
        fc = (x + o) / sq
        fr = (y + o) / sq
        c = np.floor(fc)
        r = np.floor(fr)
        in_sq = (c >= 0) & (c < sx) & (r >= 0) & (r < sy)
        ci = np.clip(c, 0, sx - 1).astype(np.intp)
        ri = np.clip(r, 0, sy - 1).astype(np.intp)
        n = self.cells_per_marker
        off = (sq - mk) / 2
        a = ((fc - c) * sq - off) * (n / mk)  # marker cell column (float)
        b = ((fr - r) * sq - off) * (n / mk)
        in_mk = (a >= 0) & (a < n) & (b >= 0) & (b < n)
        ai = np.clip(a, 0, n - 1).astype(np.intp)
        bi = np.clip(b, 0, n - 1).astype(np.intp)
        black_sq = ((ri + ci) % 2 == 0) != flip
        bit = self._cells[ri, ci, bi, ai]
        white = np.where(in_sq, np.where(black_sq, False, ~in_mk | (bit > 0)), True)
        val = np.where(white, self.white, self.black).astype(x.dtype)
        return val, on
