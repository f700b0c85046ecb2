"""The pick body limit: every frame a camera can send fits, nothing much larger does."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from monitor.daemon.api_guard import PICK_RECORD_MAX_BYTES, frame_max_bytes, pick_body_limit

W, H = 160, 120


@pytest.mark.parametrize(
    ("channels", "dtype", "ext", "params"),
    [
        (1, np.uint8, ".png", []),
        (3, np.uint8, ".png", []),
        (1, np.uint16, ".png", []),
        (3, np.uint16, ".png", [cv2.IMWRITE_PNG_COMPRESSION, 0]),
        (1, np.uint8, ".jpg", [cv2.IMWRITE_JPEG_QUALITY, 100]),
        (
            3,
            np.uint8,
            ".jpg",
            [
                cv2.IMWRITE_JPEG_QUALITY,
                100,
                cv2.IMWRITE_JPEG_SAMPLING_FACTOR,
                cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444,
            ],
        ),
    ],
)
def test_incompressible_frames_fit_the_frame_bound(
    channels: int, dtype: type, ext: str, params: list[int]
) -> None:
    """Noise is the worst case for both codecs (PNG stored blocks, JPEG q100 grows past raw)."""
    hi = int(np.iinfo(dtype).max)
    shape = (H, W) if channels == 1 else (H, W, channels)
    img = np.random.default_rng(0).integers(0, hi + 1, shape, dtype=dtype)
    ok, buf = cv2.imencode(ext, img, params)
    assert ok and len(buf) <= frame_max_bytes(W, H)


def test_pick_limit_is_a_record_and_the_largest_cameras_frame() -> None:
    big = 1 << 30
    limit = pick_body_limit([(640, 480), (2448, 2048), (1280, 1024)], big)
    assert limit.max_bytes > PICK_RECORD_MAX_BYTES + frame_max_bytes(2448, 2048)
    assert limit.max_bytes < PICK_RECORD_MAX_BYTES + frame_max_bytes(2448, 2048) + 256 * 1024
    assert "2448x2048" in limit.why
    # never above max_request_bytes, and that without any calibrated camera
    assert pick_body_limit([(2448, 2048)], 4096).max_bytes == 4096
    assert pick_body_limit([], big).max_bytes == big
