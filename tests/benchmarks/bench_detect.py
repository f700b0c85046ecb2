"""Detection of 25 5 MP ChArUco views: serial vs parallel (a thread per core).

Run: ``python -m tests.benchmarks.bench_detect``. Renders the views once (virtual cell,
industrial-5mp preset), then times ``detect_images`` with 1 worker and with one per core, and a
baseline in the same run (reading and converting the 25 files, no detection).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from monitor.sim.dataset import generate_intrinsics_dataset
from monitor.sim.presets import camera_preset
from registry.batch_detect import detect_images
from registry.core.targets import parse_target_spec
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


if __name__ == "__main__":
    main()
