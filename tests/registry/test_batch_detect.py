from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from registry.calibrate.batch_detect import detect_images
from registry.core.targets import parse_target_spec
from registry.errors import InvalidInput
from registry.io.images import list_images, read_grey


def test_parallel_detection_matches_serial_and_keeps_order(shared_data: Path) -> None:
    files = list_images(shared_data / "opencv_samples_chessboard_9x6" / "left0*.jpg")
    assert [f.name for f in files][:2] == ["left01.jpg", "left02.jpg"]
    spec = parse_target_spec("chessboard:9x6:0.025")
    ticks: list[int] = []
    parallel = detect_images(files, spec, workers=2, on_progress=ticks.append)
    serial = detect_images(files, spec, workers=1)
    assert sum(ticks) == len(files)
    for a, b in zip(parallel, serial, strict=True):
        assert a.path == b.path and a.image_size == (640, 480)
        assert a.detection is not None and b.detection is not None
        np.testing.assert_array_equal(a.detection.image_points, b.detection.image_points)


def test_unreadable_files_are_reported_not_fatal(tmp_path: Path, shared_data: Path) -> None:
    good = shared_data / "opencv_samples_chessboard_9x6" / "left01.jpg"
    bad = tmp_path / "truncated.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    out = detect_images([good, bad], parse_target_spec("chessboard:9x6:0.025"), workers=2)
    assert out[0].detection is not None and out[0].detection.n == 54
    assert out[1].detection is None and "not a readable image" in (out[1].error or "")


def test_listing_names_what_it_looked_for(tmp_path: Path) -> None:
    with pytest.raises(InvalidInput, match="no images found"):
        list_images(tmp_path)
    with pytest.raises(InvalidInput, match="no such image folder"):
        list_images(tmp_path / "missing")
    with pytest.raises(InvalidInput, match="not a readable image"):
        read_grey(tmp_path / "missing.png")


@pytest.mark.parametrize("bits", [10, 12, 16])
def test_16_bit_files_of_any_bit_depth_detect_like_the_8_bit_original(
    tmp_path: Path, shared_data: Path, bits: int
) -> None:
    """Mono10/Mono12 cameras save 16-bit files whose top bits are empty: they must read as the
    same picture, not as a near-black one."""
    import cv2

    src = shared_data / "opencv_samples_chessboard_9x6" / "left01.jpg"
    grey8 = read_grey(src)
    deep = tmp_path / f"left01_{bits}bit.png"
    assert cv2.imwrite(str(deep), (grey8.astype(np.uint16) << (bits - 8)).astype(np.uint16))
    back = read_grey(deep)
    np.testing.assert_array_equal(back, grey8)
    spec = parse_target_spec("chessboard:9x6:0.025")
    a, b = detect_images([src, deep], spec, workers=1)
    assert a.detection is not None and b.detection is not None and b.detection.n == 54
    np.testing.assert_array_equal(a.detection.image_points, b.detection.image_points)
