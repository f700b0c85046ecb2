"""Calibration images on disk: list them from a folder or a glob, read them as grey frames."""

from __future__ import annotations

import glob as globlib
import re
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from registry.errors import InvalidInput

__all__ = ["IMAGE_SUFFIXES", "list_images", "natural_key", "read_grey", "to_uint8"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")


def natural_key(p: Path) -> tuple[object, ...]:
    """Sort key putting ``img2`` before ``img10``."""
    # img2 before img10: calibration sets are numbered without zero padding as often as with.
    return tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", p.name))


def list_images(source: str | Path) -> list[Path]:
    """Image files in folder ``source`` or matching glob ``source``, in natural order."""
    p = Path(source)
    if p.is_dir():
        files = [f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES and f.is_file()]
    elif any(ch in str(source) for ch in "*?["):
        files = [Path(f) for f in globlib.glob(str(source)) if Path(f).is_file()]
    elif p.is_file():
        files = [p]
    else:
        raise InvalidInput(f"no such image folder, file or glob: {source}")
    if not files:
        raise InvalidInput(f"no images found in {source} (looked for {', '.join(IMAGE_SUFFIXES)})")
    return sorted(files, key=natural_key)


def read_grey(path: str | Path) -> NDArray[np.uint8]:
    """The image at ``path`` as a 2-D uint8 grey frame (16-bit files: :func:`to_uint8`)."""
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE | cv2.IMREAD_ANYDEPTH)
    if img is None:
        raise InvalidInput(f"{path}: not a readable image (missing, truncated or not an image)")
    return to_uint8(img)


def to_uint8(img: NDArray[Any]) -> NDArray[np.uint8]:
    """An 8-bit copy of ``img``: 16-bit data shifted down by the bits it uses.

    Industrial cameras store 10- or 12-bit data (Mono10/Mono12) in 16-bit PNG/TIFF; a fixed
    shift by 8 would leave such an image nearly black (a 12-bit white of 4095 becomes 15). The
    shift is a power of two, so the scale is linear and nothing saturates."""
    if img.dtype == np.uint16:
        shift = max(int(img.max()).bit_length() - 8, 0) if img.size else 8
        return np.right_shift(np.asarray(img, dtype=np.uint16), shift).astype(np.uint8)
    return np.asarray(img, dtype=np.uint8)
