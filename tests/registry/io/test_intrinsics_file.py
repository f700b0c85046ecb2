from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from registry.core.distortion import DistortionModel
from registry.errors import InvalidInput
from registry.io.intrinsics_file import load_intrinsics_file


def test_opencv_filestorage_yaml(shared_data: Path) -> None:
    cam = load_intrinsics_file(
        shared_data / "opencv_samples_chessboard_9x6" / "left_intrinsics.yml"
    )
    assert cam.image_size == (640, 480)
    assert cam.K[0, 0] == pytest.approx(535.9157339616320)
    assert cam.dist.shape == (5,)


def test_camera_info_and_small_json(tmp_path: Path) -> None:
    info = tmp_path / "cam.yaml"
    info.write_text(
        "image_width: 640\nimage_height: 480\ncamera_name: c1\n"
        "camera_matrix:\n  rows: 3\n  cols: 3\n"
        "  data: [500.0, 0.0, 320.0, 0.0, 501.0, 240.0, 0.0, 0.0, 1.0]\n"
        "distortion_model: equidistant\ndistortion_coefficients:\n  rows: 1\n  cols: 4\n"
        "  data: [0.01, -0.002, 0.0, 0.0]\n"
        "rectification_matrix:\n  rows: 3\n  cols: 3\n"
        "  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]\n"
        "projection_matrix:\n  rows: 3\n  cols: 4\n"
        "  data: [500.0, 0.0, 320.0, 0.0, 0.0, 501.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0]\n"
    )
    cam = load_intrinsics_file(info)
    assert cam.model is DistortionModel.FISHEYE and cam.K[1, 1] == 501.0
    small = tmp_path / "k.json"
    small.write_text(json.dumps({"K": cam.K.tolist(), "dist": [0.0] * 5, "image_size": [640, 480]}))
    np.testing.assert_array_equal(load_intrinsics_file(small).K, cam.K)


def test_bad_files_are_named(tmp_path: Path) -> None:
    bad = tmp_path / "x.json"
    bad.write_text("{not json")
    with pytest.raises(InvalidInput, match=r"x.json.*malformed JSON"):
        load_intrinsics_file(bad)
    with pytest.raises(
        InvalidInput, match=r"missing.yml: cannot open the intrinsics file: No such file"
    ):
        load_intrinsics_file(tmp_path / "missing.yml")
