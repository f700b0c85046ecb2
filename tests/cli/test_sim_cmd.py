"""``calwatch sim dataset``: the real entry point, small datasets, every bad input."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from registry.core.frames import FramedTransform
from registry.core.poses import PoseFormat
from registry.io.poses import read_pose_file
from tests.cli.helpers import calwatch

CHARUCO = "charuco:5x7:0.03:0.015:DICT_6X6_250"


def test_intrinsics_dataset(tmp_path: Path) -> None:
    out = tmp_path / "intr"
    r = calwatch(
        "sim",
        "dataset",
        "intrinsics",
        "--target",
        CHARUCO,
        "--views",
        "4",
        "--out",
        str(out),
        "--seed",
        "3",
    )
    assert r.code == 0, r.err
    assert "wrote 4 views (640x480)" in r.out
    gt = json.loads((out / "ground_truth.json").read_text())
    assert gt["kind"] == "intrinsics" and gt["target"] == CHARUCO
    assert (
        gt["camera"]["image_size"] == [640, 480] and gt["camera"]["distortion_model"] == "radtan5"
    )
    assert len(gt["views"]) == 4
    img = cv2.imread(str(out / gt["views"][0]["image"]), cv2.IMREAD_UNCHANGED)
    assert img.shape == (480, 640) and img.dtype == np.uint8
    T = FramedTransform.from_dict(gt["views"][0]["T_cam_target"])
    assert T.parent == "cam" and T.child == "target"
    again = tmp_path / "again"
    calwatch(
        "sim",
        "dataset",
        "intrinsics",
        "--target",
        CHARUCO,
        "--views",
        "4",
        "--out",
        str(again),
        "--seed",
        "3",
    )
    assert (again / "view_002.png").read_bytes() == (out / "view_002.png").read_bytes()  # seeded


@pytest.mark.parametrize(
    ("setup", "fixed"), [("eye-in-hand", "T_base_target"), ("eye-to-hand", "T_flange_target")]
)
def test_hand_eye_dataset_kuka_mm(tmp_path: Path, setup: str, fixed: str) -> None:
    out = tmp_path / setup
    r = calwatch(
        "sim", "dataset", "hand-eye", "--setup", setup, "--target", CHARUCO, "--poses", "5",
        "--pose-format", "kuka", "--units", "mm", "--robot-noise-mm", "0.2",
        "--robot-noise-deg", "0.05", "--outliers", "1", "--out", str(out), "--seed", "5",
    )  # fmt: skip
    assert r.code == 0, r.err
    gt = json.loads((out / "ground_truth.json").read_text())
    assert gt["setup"] == setup and fixed in gt and gt["robot_noise"] == {"mm": 0.2, "deg": 0.05}
    assert len(gt["outliers"]) == 1
    X = FramedTransform.from_dict(gt["X"])
    assert X.child == "cam" and X.parent == ("flange" if setup == "eye-in-hand" else "base")
    poses = read_pose_file(out / "poses.csv", PoseFormat.from_name("kuka"), "mm")
    assert len(poses) == 5
    for T, v in zip(poses, gt["views"], strict=True):
        assert np.allclose(T, v["T_base_flange_reported"]["matrix"], atol=1e-9)
    # The reported poses carry the stated noise (about 0.2 mm), not the truth.
    good = [v for v in gt["views"] if not v["stale"]]
    dt = [
        np.linalg.norm(
            np.subtract(v["T_base_flange_reported"]["matrix"], v["T_base_flange_true"]["matrix"])[
                :3, 3
            ]
        )
        for v in good
    ]
    assert 0.02e-3 < float(np.mean(dt)) < 1.5e-3
    # truth chain for every view
    T_fixed = FramedTransform.from_dict(gt[fixed])
    for v in gt["views"]:
        T_bf = FramedTransform.from_dict(v["T_base_flange_true"])
        T_ct = FramedTransform.from_dict(v["T_cam_target"])
        chain = (T_bf @ X @ T_ct) if setup == "eye-in-hand" else (T_bf.inverse() @ X @ T_ct)
        assert np.allclose(chain.matrix, T_fixed.matrix, atol=1e-9)


@pytest.mark.parametrize(
    "fmt",
    ["ur", "abb", "fanuc", "franka", "matrix", "xyz-quat-xyzw", "xyz-euler-XYZ-extrinsic-rad"],
)
def test_every_pose_format_round_trips(tmp_path: Path, fmt: str) -> None:
    out = tmp_path / "he"
    units = [] if fmt in ("ur", "abb", "fanuc", "franka") else ["--units", "m"]
    r = calwatch(
        "sim", "dataset", "hand-eye", "--setup", "eye-to-hand", "--target", CHARUCO, "--poses", "3",
        "--pose-format", fmt, *units, "--out", str(out), "--degenerate", "translation-only",
    )  # fmt: skip
    assert r.code == 0, r.err
    gt = json.loads((out / "ground_truth.json").read_text())
    poses = read_pose_file(out / "poses.csv", PoseFormat.from_name(fmt), None if not units else "m")
    for T, v in zip(poses, gt["views"], strict=True):
        assert np.allclose(T, v["T_base_flange_reported"]["matrix"], atol=1e-9)
    assert gt["degenerate"] == "translation-only"


def test_camera_file(tmp_path: Path) -> None:
    cam = {
        "K": [[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]],
        "dist": [0.01, 0, 0, 0, 0],
        "image_size": [320, 240],
    }
    f = tmp_path / "cam.json"
    f.write_text(json.dumps(cam))
    out = tmp_path / "o"
    r = calwatch(
        "sim",
        "dataset",
        "intrinsics",
        "--target",
        CHARUCO,
        "--views",
        "3",
        "--out",
        str(out),
        "--camera",
        str(f),
    )
    assert r.code == 0, r.err
    gt = json.loads((out / "ground_truth.json").read_text())
    assert gt["camera"]["image_size"] == [320, 240] and gt["camera"]["K"][0][0] == 300.0


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["intrinsics", "--target", "charuco:5x7:0.03", "--views", "3"], "invalid target spec"),
        (["intrinsics", "--target", CHARUCO, "--views", "2"], "--views"),
        (
            ["intrinsics", "--target", CHARUCO, "--views", "3", "--camera-preset", "gopro"],
            "--camera-preset",
        ),
        (
            [
                "hand-eye",
                "--setup",
                "eye-in-hand",
                "--target",
                CHARUCO,
                "--poses",
                "4",
                "--pose-format",
                "kukka",
            ],
            "unknown pose format",
        ),
        (
            [
                "hand-eye",
                "--setup",
                "eye-in-hand",
                "--target",
                CHARUCO,
                "--poses",
                "4",
                "--pose-format",
                "xyz-rotvec",
            ],
            "state them",
        ),
        (
            [
                "hand-eye",
                "--setup",
                "eye-in-hand",
                "--target",
                CHARUCO,
                "--poses",
                "4",
                "--pose-format",
                "ur",
                "--outliers",
                "4",
            ],
            "outliers",
        ),
        (
            [
                "hand-eye",
                "--setup",
                "eye-in-hand",
                "--target",
                CHARUCO,
                "--poses",
                "4",
                "--pose-format",
                "ur",
                "--robot-noise-mm",
                "-1",
            ],
            "noise",
        ),
        (
            [
                "hand-eye",
                "--setup",
                "sideways",
                "--target",
                CHARUCO,
                "--poses",
                "4",
                "--pose-format",
                "ur",
            ],
            "--setup",
        ),
    ],
)
def test_bad_input_writes_nothing(tmp_path: Path, args: list[str], fragment: str) -> None:
    out = tmp_path / "never"
    r = calwatch("sim", "dataset", *args, "--out", str(out))
    assert fragment in r.err
    if r.code == 1:  # a calwatch error: one line
        assert r.err.startswith("calwatch: error: ") and len(r.err.strip().splitlines()) == 1
    else:  # a click usage error
        assert r.code == 2 and "Error: Invalid value" in r.err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_existing_output_refused(tmp_path: Path) -> None:
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("mine")
    r = calwatch(
        "sim",
        "dataset",
        "intrinsics",
        "--target",
        CHARUCO,
        "--views",
        "3",
        "--out",
        str(tmp_path / "full"),
    )
    assert r.code == 1 and "exists and is not empty" in r.err
    assert [p.name for p in (tmp_path / "full").iterdir()] == ["keep.txt"]


def test_camera_from_opencv_file(tmp_path: Path, shared_data: Path) -> None:
    yml = shared_data / "opencv_samples_chessboard_9x6" / "left_intrinsics.yml"
    out = tmp_path / "o"
    r = calwatch(
        "sim", "dataset", "intrinsics", "--target", "chessboard:9x6:0.025", "--views", "3",
        "--out", str(out), "--camera", str(yml),
    )  # fmt: skip
    assert r.code == 0, r.err
    gt = json.loads((out / "ground_truth.json").read_text())
    assert gt["camera"]["K"][0][0] == pytest.approx(535.915733961632)
    assert gt["camera"]["distortion"][0] == pytest.approx(-0.26637261, abs=1e-7)
    r = calwatch(
        "sim", "dataset", "intrinsics", "--target", CHARUCO, "--views", "3",
        "--out", str(tmp_path / "x"), "--camera", str(yml), "--camera-preset", "webcam-640",
    )  # fmt: skip
    assert r.code == 1 and "not both" in r.err
