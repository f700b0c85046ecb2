"""Target detection over many image files, in parallel across cores.

A thread pool: OpenCV's detectors release the GIL, so threads run on all cores with no process
start-up or result pickling. Measured on this 2-core machine (12 5 MP ChArUco views, load ~2):
serial 4.17 s, 2 threads 2.96 s (1.4x), a 2-process pool 4.33 s (the processes' start-up and
OpenCV imports eat the gain). A file that cannot be read is reported, not fatal: the calibration
decides what too few views means. With ``camera``, corners are refined in locally undistorted
patches (:mod:`registry.core.corner_space`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from registry.core.camera import CameraModel
from registry.core.detect import CornerRefinement, Detection, default_min_corners, detect_target
from registry.core.targets import TargetSpec, parse_target_spec
from registry.detection_cache import CachedDetection, DetectionCache, file_sha256
from registry.errors import InvalidInput
from registry.io.images import read_grey

__all__ = ["ImageDetection", "detect_images"]


@dataclass(frozen=True)
class ImageDetection:
    """The detection in one file, or why there is none; ``image_size`` is (w, h) px."""

    path: Path
    detection: Detection | None
    image_size: tuple[int, int] | None
    error: str | None = None


def _detect_one(
    path: Path,
    spec_text: str,
    min_corners: int,
    refinement: CornerRefinement,
    cache: DetectionCache | None,
    camera: CameraModel | None,
) -> ImageDetection:
    digest = None
    if cache is not None:
        try:
            digest = file_sha256(path)
        except OSError:
            digest = None  # read_grey below says what is wrong with the file
        else:
            hit = cache.get(digest, spec_text, refinement, min_corners, camera)
            if hit is not None:
                return ImageDetection(path, hit.detection, hit.image_size)
    try:
        img = read_grey(path)
    except InvalidInput as exc:
        return ImageDetection(path, None, None, str(exc))
    if camera is not None and camera.image_size != (img.shape[1], img.shape[0]):
        return ImageDetection(path, None, (img.shape[1], img.shape[0]))  # the caller says why
    det = detect_target(
        img,
        parse_target_spec(spec_text),
        min_corners=min_corners,
        refinement=refinement,
        camera=camera,
    )
    size = (img.shape[1], img.shape[0])
    if cache is not None and digest is not None:
        cache.put(digest, spec_text, refinement, min_corners, CachedDetection(det, size), camera)
    return ImageDetection(path, det, size)


def detect_images(
    paths: Sequence[Path],
    spec: TargetSpec,
    *,
    workers: int | None = None,
    min_corners: int | None = None,
    refinement: CornerRefinement = CornerRefinement.OPENCV,
    on_progress: Callable[[int], None] | None = None,
    cache: DetectionCache | None = None,
    camera: CameraModel | None = None,
) -> list[ImageDetection]:
    """Detect ``spec`` in every file of ``paths``; results in the order of ``paths``.

    ``workers`` defaults to the number of cores; 1 runs in the calling thread (no pool).
    ``on_progress(n)`` is called with the number of files finished since the last call.
    With ``cache``, an image already detected with the same spec, refinement and detector is
    not detected again (:mod:`registry.detection_cache`). ``camera``: refine corners in locally
    undistorted patches with these intrinsics (an image of another size than ``camera``'s is
    returned with its size and no detection, for the caller to refuse); ``None``: in the image.
    """
    n_workers = workers or os.cpu_count() or 1
    text = spec.to_string()
    mc = default_min_corners(spec) if min_corners is None else int(min_corners)
    if n_workers == 1 or len(paths) == 1:
        out = []
        for p in paths:
            out.append(_detect_one(p, text, mc, refinement, cache, camera))
            if on_progress:
                on_progress(1)
        return out
    with ThreadPoolExecutor(max_workers=n_workers, thread_name_prefix="detect") as pool:
        futures = [pool.submit(_detect_one, p, text, mc, refinement, cache, camera) for p in paths]
        results = []
        for f in futures:
            results.append(f.result())
            if on_progress:
                on_progress(1)
    return results
