"""Detection of 25 5 MP ChArUco views: serial vs parallel (a thread per core), and the
detection cache cold vs warm.

Run: ``python -m tests.benchmarks.bench_detect``. Renders the views once (virtual cell,
industrial-5mp preset), then times ``detect_images`` with 1 worker and with one per core, and a
baseline in the same run (reading and converting the 25 files, no detection). Then the cache:
a cold run (empty cache: detect, hash and store each view) and a warm one (every view from the
cache, as ``calibrate hand-eye`` after ``calibrate intrinsics`` on the same images), both with a
thread per core; the warm corners must equal the cold ones exactly.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from monitor.sim.dataset import generate_intrinsics_dataset
from monitor.sim.presets import camera_preset
from registry.calibrate.batch_detect import ImageDetection, detect_images
from registry.core.targets import TargetSpec, parse_target_spec
from registry.detection_cache import DetectionCache
from registry.io.images import list_images, read_grey

SPEC = "charuco:12x9:0.03:0.022:DICT_5X5_250"
VIEWS = 25


def main() -> None:
    spec = parse_target_spec(SPEC)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "views"
        t = time.perf_counter()
        generate_intrinsics_dataset(out, camera_preset("industrial-5mp"), spec, VIEWS, 1)
        print(f"rendered {VIEWS} views of 2448x2048 in {time.perf_counter() - t:.1f} s")
        files = list_images(out)
        t = time.perf_counter()
        for f in files:
            read_grey(f)
        base = time.perf_counter() - t
        t = time.perf_counter()
        serial = detect_images(files, spec, workers=1)
        t_serial = time.perf_counter() - t
        cores = os.cpu_count() or 1
        t = time.perf_counter()
        parallel = detect_images(files, spec, workers=cores)
        t_par = time.perf_counter() - t
        corners = sum(d.detection.n for d in serial if d.detection)
        assert corners == sum(d.detection.n for d in parallel if d.detection)
        print(f"baseline (read 25 PNGs): {base:.2f} s")
        print(
            f"serial detection:   {t_serial:.2f} s ({t_serial / base:.1f}x baseline), "
            f"{corners} corners"
        )
        print(
            f"parallel ({cores} workers): {t_par:.2f} s ({t_par / base:.1f}x baseline); "
            f"speed-up {t_serial / t_par:.2f}x"
        )
        _bench_cache(files, spec, cores, Path(tmp) / "cache")


def _bench_cache(files: list[Path], spec: TargetSpec, cores: int, root: Path) -> None:
    cold_cache = DetectionCache(root)
    t = time.perf_counter()
    cold = detect_images(files, spec, workers=cores, cache=cold_cache)
    t_cold = time.perf_counter() - t
    warm_cache = DetectionCache(root)
    t = time.perf_counter()
    warm = detect_images(files, spec, workers=cores, cache=warm_cache)
    t_warm = time.perf_counter() - t
    assert warm_cache.hits == len(files) and cold_cache.misses == len(files)
    _assert_identical(cold, warm)
    sizes = [p.stat().st_size for p in root.rglob("*.json")]
    print(
        f"detection cache ({cores} workers): cold {t_cold:.2f} s, warm {t_warm:.3f} s; "
        f"warm/cold {t_warm / t_cold:.3f} ({t_cold / t_warm:.0f}x faster, "
        f"{t_cold - t_warm:.2f} s saved per {len(files)} views); "
        f"entries {min(sizes) / 1024:.1f}-{max(sizes) / 1024:.1f} KB"
    )


def _assert_identical(a: list[ImageDetection], b: list[ImageDetection]) -> None:
    for x, y in zip(a, b, strict=True):
        assert x.detection is not None and y.detection is not None
        assert np.array_equal(x.detection.image_points, y.detection.image_points)


if __name__ == "__main__":
    main()
