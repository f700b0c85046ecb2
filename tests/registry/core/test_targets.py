"""Target specs: parsing, round trips, geometry against OpenCV's board objects."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from registry.core.targets import (
    ArucoGridSpec,
    ArucoSpec,
    CharucoSpec,
    ChessboardSpec,
    TargetKind,
    make_board,
    marker_bits,
    parse_target_spec,
)
from registry.errors import InvalidInput, InvalidTargetSpec

SPECS = [
    "chessboard:9x6:0.025",
    "charuco:5x7:0.04:0.02:DICT_6X6_250",
    "charuco:5x6:0.036195:0.018256:DICT_6X6_250:legacy",
    "aruco:DICT_5X5_250:7:0.1",
    "arucogrid:DICT_6X6_250:5x7:0.04:0.01",
    "arucogrid:DICT_4X4_250:3x2:0.05:0.012:17",
]


@pytest.mark.parametrize("text", SPECS)
def test_round_trip(text: str) -> None:
    spec = parse_target_spec(text)
    assert parse_target_spec(spec.to_string()) == spec
    assert spec.to_string() == text


def test_fields() -> None:
    c = parse_target_spec("charuco:5x7:0.04:0.02:DICT_6X6_250:legacy")
    assert isinstance(c, CharucoSpec)
    assert (c.squares_x, c.squares_y, c.square_m, c.marker_m, c.legacy) == (5, 7, 0.04, 0.02, True)
    assert c.kind is TargetKind.CHARUCO
    a = parse_target_spec("aruco:DICT_5X5_250:7:0.100")
    assert a == ArucoSpec("DICT_5X5_250", 7, 0.1)
    g = parse_target_spec("arucogrid:DICT_4X4_250:3x2:0.05:0.012:17")
    assert isinstance(g, ArucoGridSpec) and g.marker_ids == [17, 18, 19, 20, 21, 22]


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("chess:9x6:0.025", "unknown target kind"),
        ("chessboard:9by6:0.025", "must look like 9x6"),
        ("chessboard:9x6", "expected chessboard:COLSxROWS:SQUARE_M"),
        ("chessboard:9x6:-1", "positive length"),
        ("chessboard:9x6:abc", "length in metres"),
        ("charuco:5x7:0.04:0.05:DICT_6X6_250", "smaller than the square"),
        ("charuco:5x7:0.04:0.02:DICT_NOPE", "unknown ArUco dictionary"),
        ("charuco:5x7:0.04:0.02:DICT_6X6_250:old", "expected charuco:"),
        ("charuco:40x40:0.04:0.02:DICT_4X4_50", "too few markers"),
        ("aruco:DICT_4X4_50:50:0.1", "0..49"),
        ("aruco:DICT_4X4_50:x:0.1", "integer"),
        ("arucogrid:DICT_4X4_50:10x10:0.04:0.01", "exceed"),
    ],
)
def test_bad_specs(text: str, fragment: str) -> None:
    with pytest.raises(InvalidTargetSpec, match=fragment) as info:
        parse_target_spec(text)
    assert isinstance(info.value, InvalidInput) and isinstance(info.value, ValueError)


def test_chessboard_points_and_ambiguity() -> None:
    s = ChessboardSpec(9, 6, 0.025)
    P = s.object_points()
    assert P.shape == (54, 3)
    assert np.allclose(P[1], [0.025, 0, 0]) and np.allclose(P[9], [0, 0.025, 0])
    assert not s.order_ambiguous  # 10x7 squares
    assert ChessboardSpec(7, 5, 0.02).order_ambiguous  # 8x6 squares


@pytest.mark.parametrize("legacy", [False, True])
def test_charuco_points_match_opencv(legacy: bool) -> None:
    s = CharucoSpec(5, 6, 0.04, 0.02, "DICT_6X6_250", legacy)
    board = make_board(s)
    assert board.getLegacyPattern() is legacy
    ref = np.asarray(board.getChessboardCorners(), np.float64)
    assert np.abs(s.object_points() - ref).max() < 1e-7


def test_legacy_flag_changes_even_row_layout() -> None:
    cur = make_board(CharucoSpec(5, 6, 0.04, 0.02, "DICT_6X6_250"))
    old = make_board(CharucoSpec(5, 6, 0.04, 0.02, "DICT_6X6_250", legacy=True))
    assert not np.allclose(cur.getObjPoints()[0], old.getObjPoints()[0])


def test_grid_points_match_opencv() -> None:
    s = ArucoGridSpec("DICT_4X4_250", 3, 2, 0.05, 0.012, 17)
    board = make_board(s)
    ref = np.vstack([np.asarray(q, np.float64) for q in board.getObjPoints()])
    assert np.abs(s.object_points() - ref).max() < 1e-7
    assert list(np.asarray(board.getIds()).ravel()) == s.marker_ids


def test_single_marker_frame_is_ippe_square_order() -> None:
    P = ArucoSpec("DICT_5X5_250", 3, 0.1).object_points()
    assert np.allclose(P[0], [-0.05, 0.05, 0]) and np.allclose(P[2], [0.05, -0.05, 0])


def test_marker_bits_have_black_border() -> None:
    b = marker_bits("DICT_6X6_250", 3)
    assert b.shape == (8, 8)
    assert b[0].sum() == 0 and b[:, -1].sum() == 0 and b[1:-1, 1:-1].sum() > 0


@given(
    cols=st.integers(2, 30),
    rows=st.integers(2, 30),
    square=st.floats(1e-3, 0.5, allow_nan=False),
    ratio=st.floats(0.2, 0.9),
    legacy=st.booleans(),
)
def test_spec_round_trip_property(
    cols: int, rows: int, square: float, ratio: float, legacy: bool
) -> None:
    for spec in (
        ChessboardSpec(cols, rows, square),
        CharucoSpec(cols, rows, square, square * ratio, "DICT_6X6_1000", legacy),
        ArucoGridSpec("DICT_6X6_1000", cols, rows, square, square * ratio, 3),
    ):
        assert parse_target_spec(spec.to_string()) == spec
