from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from registry.errors import InvalidInput
from registry.io.ros_industrial import read_ros_industrial_dataset


def test_reads_the_published_charuco_set(shared_data: Path) -> None:
    ds = read_ros_industrial_dataset(shared_data / "industrial_calibration_test_set_charuco")
    assert len(ds.images) == len(ds.poses) == 16
    assert ds.eye_to_hand
    assert ds.target_spec == "charuco:5x7:0.036195:0.018256:DICT_6X6_250"
    np.testing.assert_allclose(np.diag(ds.K), [1352.02747, 1356.14287, 1.0])
    # poses/0.yaml: x 0.113074..., quaternion (qx, qy, qz, qw) = (-0.5186, 0.8156, 0.0932, 0.2390)
    T0 = ds.poses[0]
    assert (T0.parent, T0.child) == ("base", "flange")
    np.testing.assert_allclose(T0.t, [0.113074204220918, 0.5892802789268905, 0.652673790716681])
    assert ds.images[3].name == "3.png"


def test_missing_pose_file_is_named(tmp_path: Path) -> None:
    (tmp_path / "images").mkdir()
    (tmp_path / "images" / "0.png").write_bytes(b"")
    (tmp_path / "cal_data.yaml").write_text(
        "data:\n  - image: images/0.png\n    pose: poses/0.yaml\n"
    )
    with pytest.raises(InvalidInput, match=r"poses/0.yaml: file not found"):
        read_ros_industrial_dataset(tmp_path)


def test_truncated_yaml_is_refused(tmp_path: Path) -> None:
    (tmp_path / "cal_data.yaml").write_text("data:\n  - image: [images/0.png\n")
    with pytest.raises(InvalidInput, match="malformed YAML"):
        read_ros_industrial_dataset(tmp_path)
