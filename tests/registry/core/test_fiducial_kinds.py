"""Fiducial specs of every kind: parsing, validation with clear errors, points, the minimum rule."""

from __future__ import annotations

import numpy as np
import pytest

from monitor.config import CameraConfig
from registry.core.fiducial import FiducialNotFound, MarkerFiducial
from registry.core.fiducial_kinds import (
    BoardFiducial,
    FiducialPoints,
    PlateFiducial,
    TooFewPoints,
    check_min_points,
    fiducial_object_points,
    make_fiducial_detector,
    parse_fiducial_spec,
)
from registry.core.marker_plate import parse_marker_plate
from registry.core.targets import ArucoGridSpec, CharucoSpec
from registry.errors import InvalidInput

PLATE = "markerplate:DICT_4X4_50:0.03:1@-0.05,0.05;2@0.05,0.05;3@0.05,-0.05;4@-0.05,-0.05,90"


def test_every_kind_parses() -> None:
    assert isinstance(parse_fiducial_spec("aruco:DICT_5X5_250:7:0.08"), MarkerFiducial)
    board = parse_fiducial_spec("charuco:4x4:0.032:0.024:DICT_4X4_50")
    assert isinstance(board, BoardFiducial) and isinstance(board.spec, CharucoSpec)
    grid = parse_fiducial_spec("arucogrid:DICT_4X4_50:3x3:0.03:0.01:5")
    assert isinstance(grid, BoardFiducial) and isinstance(grid.spec, ArucoGridSpec)
    assert grid.spec.first_id == 5
    plate = parse_fiducial_spec(PLATE)
    assert isinstance(plate, PlateFiducial)
    assert plate.spec.marker_ids == [1, 2, 3, 4]
    assert plate.spec.markers[3].yaw_deg == 90.0


def test_marker_plate_round_trips_and_places_its_corners() -> None:
    spec = parse_marker_plate(PLATE)
    assert parse_marker_plate(spec.to_string()) == spec
    C = spec.marker_corners()
    assert C.shape == (4, 4, 3)
    # Marker 1 unturned: TL at centre + (-s/2, +s/2) (y up); marker 4 turned 90 deg: TL at
    # centre + R(90) (-s/2, s/2) = centre + (-s/2, -s/2).
    np.testing.assert_allclose(C[0, 0], [-0.065, 0.065, 0.0], atol=1e-12)
    np.testing.assert_allclose(C[3, 0], [-0.065, -0.065, 0.0], atol=1e-12)
    ids, P = fiducial_object_points(PlateFiducial(spec))
    assert ids.tolist() == sorted(ids.tolist()) and ids[0] == 4 and P.shape == (16, 3)


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("chessboard:9x6:0.025", "chessboard cannot be a fiducial"),
        ("circles:4x11:0.02", "unknown fiducial kind 'circles'"),
        ("charuco:4x4:0.03:0.04:DICT_4X4_50", "marker size must be smaller"),
        ("arucogrid:DICT_4X4_50:3x3:0.03", "expected arucogrid:DICT:COLSxROWS"),
        ("markerplate:DICT_4X4_50:0.03", "expected markerplate:DICT:SIDE_M:ID@X,Y"),
        ("markerplate:DICT_4X4_50:0.03:1@0,0", "at least 2 markers"),
        ("markerplate:DICT_4X4_50:0.03:1@0,0;1@0.1,0", r"marker id\(s\) \[1\] listed twice"),
        ("markerplate:DICT_4X4_50:0.03:1@0,0;2@0.02,0", "markers 1 and 2 overlap"),
        ("markerplate:DICT_4X4_50:0.03:1@0,0;60@0.1,0", "marker id 60 is not in DICT_4X4_50"),
        ("markerplate:DICT_4X4_50:0.03:1@0,0;2@0.1", "marker entry '2@0.1': expected ID@X,Y"),
        ("markerplate:DICT_4X4_50:0.03:1@0,0;2@0.1,y", "marker y must be a number, got 'y'"),
        ("markerplate:DICT_4X4_50:-0.03:1@0,0;2@0.1,0", "marker side must be 0 < side"),
        ("markerplate:DICT_9X9:0.03:1@0,0;2@0.1,0", "unknown ArUco dictionary"),
    ],
)
def test_bad_spec_says_what_is_wrong(spec: str, match: str) -> None:
    with pytest.raises(InvalidInput, match=match):
        parse_fiducial_spec(spec)


def test_config_refuses_a_bad_fiducial_naming_the_forms() -> None:
    base = {"serial": "S1", "lens": "L1", "source": "sim:demo"}
    with pytest.raises(ValueError, match=r"chessboard cannot be a fiducial.*markerplate:DICT"):
        CameraConfig.model_validate({**base, "fiducial": "chessboard:9x6:0.025"})
    cfg = CameraConfig.model_validate({**base, "fiducial": PLATE})
    assert isinstance(cfg.fiducial_kind(), PlateFiducial)


def _blank() -> np.ndarray:
    return np.full((120, 160), 200, np.uint8)


def test_nothing_in_view_is_not_found_for_every_kind() -> None:
    for spec in ("aruco:DICT_4X4_50:3:0.05", "charuco:4x4:0.03:0.02:DICT_4X4_50", PLATE):
        detect = make_fiducial_detector(parse_fiducial_spec(spec))
        with pytest.raises(FiducialNotFound):
            detect(_blank(), None)


def test_minimum_points_rule_of_a_charuco_board() -> None:
    """Six corners on one row are a line (tilt about it unobservable): too few; over two rows
    and two columns they make a frame."""
    fid = parse_fiducial_spec("charuco:8x4:0.03:0.02:DICT_4X4_50")
    assert isinstance(fid, BoardFiducial) and isinstance(fid.spec, CharucoSpec)
    ids_all, P_all = fiducial_object_points(fid)
    row = ids_all[:6]  # the first row of 7 inner corners
    with pytest.raises(TooFewPoints, match="1 row"):
        check_min_points(fid, FiducialPoints(row, P_all[row], np.zeros((6, 2))))
    two_rows = np.r_[ids_all[:3], ids_all[7:10]]
    check_min_points(fid, FiducialPoints(two_rows, P_all[two_rows], np.zeros((6, 2))))
    five = ids_all[[0, 1, 7, 8, 9]]
    with pytest.raises(TooFewPoints, match=">= 6 ChArUco corners"):
        check_min_points(fid, FiducialPoints(five, P_all[five], np.zeros((5, 2))))


def test_minimum_points_rule_of_a_marker_plate() -> None:
    fid = parse_fiducial_spec(PLATE)
    assert isinstance(fid, PlateFiducial)
    ids_all, P_all = fiducial_object_points(fid)
    one = ids_all[:4]
    with pytest.raises(TooFewPoints, match=">= 2 whole markers"):
        check_min_points(fid, FiducialPoints(one, P_all[:4], np.zeros((4, 2))))
    check_min_points(fid, FiducialPoints(ids_all[:8], P_all[:8], np.zeros((8, 2))))
