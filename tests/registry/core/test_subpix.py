"""Sub-pixel corner refinement against analytic, box-filtered corner images."""

from __future__ import annotations

import cv2
import numpy as np

from registry.core.subpix import refine_quads, refine_saddles


def coverage(a: float, b: float, c: np.ndarray) -> np.ndarray:
    return np.clip(np.minimum(b, c + 0.5) - np.maximum(a, c - 0.5), 0, 1)


def chessboard(u0: float, v0: float, sq: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    us, vs = np.arange(320.0), np.arange(240.0)
    img = np.full((240, 320), 200.0)
    for i in range(6):
        for j in range(5):
            if (i + j) % 2 == 0:
                img -= 200 * np.outer(
                    coverage(v0 + (j - 1) * sq, v0 + j * sq, vs),
                    coverage(u0 + (i - 1) * sq, u0 + i * sq, us),
                )
    P = np.array([[u0 + sq * i, v0 + sq * j] for j in range(4) for i in range(5)])
    return img, P


def test_saddles_beat_cornersubpix_at_any_phase() -> None:
    worst_cv, worst = 0.0, 0.0
    for fu, fv in [(0.0, 0.0), (0.3, 0.9), (0.25, 0.1), (0.5, 0.5), (0.7, 0.35)]:
        img, P = chessboard(100 + fu, 80 + fv)
        start = P + 0.3
        cv = cv2.cornerSubPix(
            img.astype(np.float32),
            start.astype(np.float32).reshape(-1, 1, 2),
            (5, 5),
            (-1, -1),
            (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-6),
        ).reshape(-1, 2)
        ours = refine_saddles(img, start, 6.0, sigma_px=1.5)
        worst_cv = max(worst_cv, float(np.abs(cv - P).max()))
        worst = max(worst, float(np.abs(ours - P).max()))
    assert worst < 0.03
    assert worst_cv > 2 * worst  # the reason this module exists (OpenCV 5.1: ~0.07 px)


def test_saddle_at_image_border_keeps_input() -> None:
    img, _ = chessboard(100.2, 80.6)
    out = refine_saddles(img, np.array([[1.0, 1.0]]), 6.0)  # at the image border
    assert np.allclose(out, [[1.0, 1.0]])


def test_quad_corners_from_edges() -> None:
    """A dark square on white (a marker outline): corners from edge fits, sub-pixel exact."""
    us, vs = np.arange(200.0), np.arange(160.0)
    a, b, c, d = 50.37, 140.81, 40.62, 120.14  # u0, u1, v0, v1
    img = 220 - 190 * np.outer(coverage(c, d, vs), coverage(a, b, us))
    quad = np.array([[[a, c], [b, c], [b, d], [a, d]]]) + np.array([0.6, -0.5])
    out = refine_quads(img, quad, cells=8, sigma_px=0.8)
    assert np.abs(out[0] - [[a, c], [b, c], [b, d], [a, d]]).max() < 0.02
