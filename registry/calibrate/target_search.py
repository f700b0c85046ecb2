"""When the target is found in no image at all: say so, and say what the images do show.

A wrong target spec on the right images (another board size, squares counted instead of inner
corners, another dictionary) detects nothing in every view. Rather than a solver's "too few
views", :func:`check_target_found` raises :class:`TargetNotFound` naming the spec and the
number of images, and looks at the first readable image for what is there: ArUco markers of
which family (and ids), or a chessboard with one corner fewer per side.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from registry.calibrate.batch_detect import ImageDetection
from registry.core.detect import detect_markers
from registry.core.targets import ArucoGridSpec, ArucoSpec, CharucoSpec, ChessboardSpec, TargetSpec
from registry.errors import InvalidInput
from registry.io.images import read_grey

__all__ = ["TargetNotFound", "check_target_found", "what_is_visible"]

# One dictionary per family: a family's smaller dictionaries are its first ids.
_FAMILIES = (
    ("DICT_4X4", "DICT_4X4_1000"),
    ("DICT_5X5", "DICT_5X5_1000"),
    ("DICT_6X6", "DICT_6X6_1000"),
    ("DICT_7X7", "DICT_7X7_1000"),
    ("DICT_ARUCO_ORIGINAL", "DICT_ARUCO_ORIGINAL"),
    ("DICT_APRILTAG_36h11", "DICT_APRILTAG_36h11"),
)
_SIZES = (50, 100, 250, 1000)


class TargetNotFound(InvalidInput, LookupError):
    """The target of ``spec`` was found in none of ``n_images`` images."""

    def __init__(self, spec: str, n_images: int, seen: str | None) -> None:
        self.spec = spec
        self.n_images = n_images
        self.seen = seen
        what = f": {seen}" if seen else ""
        super().__init__(
            f"no target {spec} found in any of the {n_images} images{what}; check the spec "
            "(rows x cols: inner corners for a chessboard, squares for ChArUco; square and "
            "marker sizes; the ArUco dictionary)"
        )


def _family_name(family: str, max_id: int) -> str:
    """``DICT_6X6 (ids .. fit DICT_6X6_50 and larger)``: the ids cannot tell the sizes apart."""
    if family.endswith(("ORIGINAL", "36h11")):
        return family
    size = next((s for s in _SIZES if max_id < s), _SIZES[-1])
    return f"{family}_{size}" + (" or larger" if size < _SIZES[-1] else "")


def _markers(img: NDArray[np.uint8]) -> tuple[str, int, int, int] | None:
    """The family with the most markers in ``img``: (dictionary, count, lowest id, highest id)."""
    best: tuple[str, int, int, int] | None = None
    for family, dictionary in _FAMILIES:
        ids, _ = detect_markers(img, dictionary, refine_subpix=False)
        if len(ids) >= 2 and (best is None or len(ids) > best[1]):
            best = (_family_name(family, int(ids.max())), len(ids), int(ids.min()), int(ids.max()))
    return best


def _board_ids(spec: TargetSpec) -> tuple[int, int] | None:
    """The first and last marker id of a board spec."""
    if isinstance(spec, CharucoSpec):
        return 0, (spec.squares_x * spec.squares_y) // 2 - 1
    if isinstance(spec, ArucoGridSpec):
        return spec.first_id, spec.first_id + spec.cols * spec.rows - 1
    return None


def what_is_visible(spec: TargetSpec, image: NDArray[np.uint8]) -> str | None:
    """A short account of the calibration targets visible in ``image`` (grey uint8), or None."""
    parts = []
    found = _markers(image)
    kind = spec.to_string().split(":", 1)[0]
    if found is not None:
        name, n, lo, hi = found
        missing = f"id {spec.marker_id}" if isinstance(spec, ArucoSpec) else f"{kind} corners"
        parts.append(f"found {n} ArUco markers from {name} (ids {lo}-{hi}) but no {missing}")
        dictionary = getattr(spec, "dictionary", None)
        if dictionary is not None and not name.startswith(dictionary.rsplit("_", 1)[0]):
            parts.append(f"the spec names {dictionary}")
        board = _board_ids(spec)
        if board is not None and (lo < board[0] or hi > board[1]):
            parts.append(f"a {spec.to_string()} board has marker ids {board[0]}-{board[1]} only")
    if isinstance(spec, ChessboardSpec) and spec.cols > 2 and spec.rows > 2:
        smaller = (spec.cols - 1, spec.rows - 1)
        ok, _ = cv2.findChessboardCornersSB(image, smaller, flags=cv2.CALIB_CB_NORMALIZE_IMAGE)
        if ok:
            parts.append(
                f"a {smaller[0]}x{smaller[1]} chessboard is visible: the spec counts inner "
                "corners, one fewer than squares per side"
            )
    return "; ".join(parts) or None


def check_target_found(
    detections: Sequence[ImageDetection], spec: TargetSpec, *, max_looks: int = 1
) -> None:
    """Raise :class:`TargetNotFound` when no readable image shows the target (the first
    ``max_looks`` readable images are examined for what they do show)."""
    readable = [d for d in detections if d.detection is not None]
    if not readable or any(d.detection is not None and d.detection.found for d in readable):
        return
    seen = None
    for d in readable[:max_looks]:
        try:
            seen = what_is_visible(spec, read_grey(d.path))
        except InvalidInput:  # a file that changed since: nothing to add
            continue
        if seen:
            break
    raise TargetNotFound(spec.to_string(), len(detections), seen)
