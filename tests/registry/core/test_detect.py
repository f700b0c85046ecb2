"""Detection on the real images in ../shared/data (see each PROVENANCE.md)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from registry.core.detect import CornerRefinement, Detection, detect_markers, detect_target
from registry.core.targets import ArucoSpec, parse_target_spec
from registry.errors import InvalidInput


def grey(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    assert img is not None, path
    return np.asarray(img)


@pytest.mark.parametrize(
    ("refinement", "rms_range"),
    [
        # left_intrinsics.yml's own avg error is 0.392591 px (OpenCV's pipeline, the default).
        (CornerRefinement.OPENCV, (0.36, 0.42)),
        (CornerRefinement.CALWATCH, (0.0, 0.3)),
    ],
)
def test_chessboard_9x6_all_left_views(
    shared_data: Path, refinement: CornerRefinement, rms_range: tuple[float, float]
) -> None:
    spec = parse_target_spec("chessboard:9x6:0.025")
    files = sorted((shared_data / "opencv_samples_chessboard_9x6").glob("left*.jpg"))
    assert len(files) == 13
    obj, img = [], []
    for f in files:
        det = detect_target(grey(f), spec, refinement=refinement)
        assert det.n == 54 and not det.weak, f.name
        obj.append(det.object_points.astype(np.float32))
        img.append(det.image_points.astype(np.float32))
    # left_intrinsics.yml (fixed aspect ratio): f 535.9157, c (342.2832, 235.5708)
    rms, K, *_ = cv2.calibrateCamera(
        obj, img, (640, 480), np.eye(3), None, flags=cv2.CALIB_FIX_ASPECT_RATIO
    )
    assert rms_range[0] < rms < rms_range[1]
    assert K[0, 0] == pytest.approx(535.9157, rel=0.01)
    assert K[0, 2] == pytest.approx(342.2832, abs=3) and K[1, 2] == pytest.approx(235.5708, abs=3)


def test_chessboard_order_does_not_flip_under_180_turn(shared_data: Path) -> None:
    """Each physical corner keeps its id when the same view is turned 180°."""
    spec = parse_target_spec("chessboard:9x6:0.025")
    for name in ("left01.jpg", "left07.jpg", "left12.jpg"):
        img = grey(shared_data / "opencv_samples_chessboard_9x6" / name)
        a = detect_target(img, spec)
        b = detect_target(np.ascontiguousarray(img[::-1, ::-1]), spec)
        back = np.array([img.shape[1] - 1, img.shape[0] - 1]) - b.image_points
        # A flipped order would be a whole square (~25 px) off; cornerSubPix's iterations are
        # not exactly symmetric under the turn (0.013 px here), the saddle fit is (< 0.005).
        assert np.abs(back - a.image_points).max() < 0.05, name


@pytest.mark.parametrize(
    ("refinement", "max_rms"),
    # The reference's RMS is 0.182 px; OpenCV 5's CharucoDetector corners give 0.188 here.
    [(CornerRefinement.OPENCV, 0.19), (CornerRefinement.CALWATCH, 0.182)],
)
def test_charuco_tutorial_views(
    shared_data: Path, refinement: CornerRefinement, max_rms: float
) -> None:
    spec = parse_target_spec("charuco:5x7:0.04:0.02:DICT_6X6_250")
    obj, img = [], []
    for f in sorted((shared_data / "opencv_contrib_charuco_calib").glob("img_*.jpg")):
        det = detect_target(grey(f), spec, refinement=refinement)
        assert det.n == 24 and not det.weak, f.name
        assert np.array_equal(det.ids, np.arange(24))
        obj.append(det.object_points.astype(np.float32))
        img.append(det.image_points.astype(np.float32))
    rms, K, *_ = cv2.calibrateCamera(obj, img, (640, 480), None, None)
    # tutorial_camera_charuco.yml: fx 452.5107, RMS 0.182. Only 4 views and 5 free distortion
    # terms: f is poorly determined (OpenCV 5.1's own corners give 457-460, ours 468; with
    # CALIB_FIX_K3 OpenCV's give 325): the reprojection RMS is the meaningful check.
    assert rms <= max_rms
    assert K[0, 0] == pytest.approx(452.5107, rel=0.04)


GOLD_IMAGES = [
    "singlemarkersoriginal.jpg",
    "choriginal.jpg",
    "chocclusion_original.jpg",
    "gboriginal.jpg",
]


def _dictionary(folder: Path, name: str) -> object:
    if name.startswith("DICT_"):
        return name
    fs = cv2.FileStorage(str(folder / name), cv2.FILE_STORAGE_READ)
    d = cv2.aruco.Dictionary()
    d.readDictionary(fs.root())
    return d


@pytest.mark.parametrize("name", GOLD_IMAGES)
@pytest.mark.parametrize("subpix", [False, True])
def test_aruco_gold_corners(shared_data: Path, name: str, subpix: bool) -> None:
    folder = shared_data / "opencv_contrib_aruco_detection"
    entry = json.loads((folder / "gold_corners.json").read_text())[name]
    gold = {int(k): np.reshape(v, (4, 2)) for k, v in entry["markers"].items()}
    ids, C = detect_markers(
        grey(folder / name), _dictionary(folder, entry["dictionary"]), refine_subpix=subpix
    )
    assert sorted(ids.tolist()) == sorted(gold)
    err = max(float(np.abs(C[list(ids).index(k)] - g).max()) for k, g in gold.items())
    # Gold corners are the unrefined integer corners of the C++ test (1 px): OpenCV's unrefined
    # corners match them exactly. Sub-pixel edge fitting moves them by up to ~1.2 px on the
    # blurred JPEG photos (~1.8 px on the grid board photo).
    assert err <= (1.0 if not subpix else 2.0)
    if not subpix:
        assert err <= 1e-9 or name == "gboriginal.jpg"


def test_single_marker_and_grid_on_real_photo(shared_data: Path) -> None:
    img = grey(shared_data / "opencv_contrib_aruco_detection" / "singlemarkersoriginal.jpg")
    det = detect_target(img, ArucoSpec("DICT_6X6_250", 40, 0.05))
    assert det.n == 4 and not det.weak
    assert np.abs(det.image_points - [[359, 310], [404, 310], [410, 350], [362, 350]]).max() < 1.5
    missing = detect_target(img, ArucoSpec("DICT_6X6_250", 41, 0.05))
    assert not missing.found and missing.weak
    grid = detect_target(img, parse_target_spec("arucogrid:DICT_6X6_250:5x5:0.04:0.01:20"))
    # ids 20..44 of the grid: markers 23 and 40 of the photo; 62, 98, 124, 203 are not in it
    assert set(grid.ids.tolist()) == {92, 93, 94, 95, 160, 161, 162, 163} and not grid.weak


def test_weak_threshold(shared_data: Path) -> None:
    img = grey(shared_data / "opencv_contrib_charuco_calib" / "img_00.jpg")
    spec = parse_target_spec("charuco:5x7:0.04:0.02:DICT_6X6_250")
    assert detect_target(img, spec, min_corners=25).weak
    assert not detect_target(img, spec, min_corners=24).weak


def test_not_found_is_empty_detection() -> None:
    blank = np.full((120, 160), 128, np.uint8)
    for text in ("chessboard:9x6:0.025", "charuco:5x7:0.04:0.02:DICT_6X6_250"):
        det = detect_target(blank, parse_target_spec(text))
        assert isinstance(det, Detection) and det.n == 0 and det.weak
        assert det.image_points.shape == (0, 2) and det.object_points.shape == (0, 3)


@pytest.mark.parametrize(
    "bad",
    [np.zeros((48, 64, 3), np.uint8), np.zeros((48, 64), np.float32), np.zeros((4, 4), np.uint8)],
)
def test_bad_image_rejected(bad: np.ndarray) -> None:
    with pytest.raises(InvalidInput, match="image"):
        detect_target(bad, parse_target_spec("chessboard:9x6:0.025"))
