"""Intrinsics runs on the real datasets, against their published reference calibrations.

The references were made with OpenCV's own corner refinement, calwatch's default; with default
settings calwatch reproduces them to the issue's tolerances. The optional saddle refinement
(``refinement=calwatch``) lands a little further from them: it is pinned here too so neither can
drift unnoticed.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from registry.calibrate.intrinsics import run_intrinsics
from registry.core.detect import CornerRefinement
from registry.core.targets import parse_target_spec
from registry.io.images import list_images

CHESS = "opencv_samples_chessboard_9x6"
CHARUCO = "opencv_contrib_charuco_calib"


def test_9x6_set_reproduces_left_intrinsics_yml_with_default_settings(shared_data: Path) -> None:
    run = run_intrinsics(
        list_images(shared_data / CHESS / "left*.jpg"),
        parse_target_spec("chessboard:9x6:0.025"),
        fix_aspect_ratio=True,
        workers=1,
    )
    K, rms = run.solution.K, run.solution.rms_px
    # left_intrinsics.yml: f 535.9157, c (342.2832, 235.5708), avg error 0.392591 px.
    assert abs(K[0, 0] - 535.9157) < 0.5 and abs(K[1, 1] - 535.9157) < 0.5
    assert abs(K[0, 2] - 342.2832) < 0.5 and abs(K[1, 2] - 235.5708) < 0.5
    assert abs(rms - 0.392591) < 0.03
    assert run.solution.views_rejected == ()


def test_9x6_set_with_the_saddle_refinement(shared_data: Path) -> None:
    run = run_intrinsics(
        list_images(shared_data / CHESS / "left*.jpg"),
        parse_target_spec("chessboard:9x6:0.025"),
        fix_aspect_ratio=True,
        refinement=CornerRefinement.CALWATCH,
        workers=1,
    )
    K = run.solution.K
    # Half the reference's reprojection error; f 0.55 % below it.
    assert run.solution.rms_px < 0.2
    assert K[0, 0] == pytest.approx(535.9157, rel=0.01)


def test_charuco_tutorial_set_within_1p5_percent_with_default_settings(
    shared_data: Path,
) -> None:
    spec = parse_target_spec("charuco:5x7:0.04:0.02:DICT_6X6_250")
    run = run_intrinsics(list_images(shared_data / CHARUCO), spec, workers=1)
    K = run.solution.K
    # tutorial_camera_charuco.yml: fx 452.5107, fy 456.7671 (4 views: +-1.5 %).
    assert abs(K[0, 0] / 452.5107 - 1) < 0.015
    assert abs(K[1, 1] / 456.7671 - 1) < 0.015
    saddle = run_intrinsics(
        list_images(shared_data / CHARUCO), spec, refinement=CornerRefinement.CALWATCH, workers=1
    )
    assert saddle.solution.rms_px <= 0.182  # the reference's own RMS
