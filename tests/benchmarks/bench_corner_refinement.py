"""Which corner refinement recovers the true focal length better: calwatch's or OpenCV's?

Renders 640x480 datasets of the virtual cell (blur, noise, vignetting as `calwatch sim dataset`
writes them), detects with both refinements, calibrates with the same solver, and prints the
focal-length error against ground truth.
Run: ``python -m tests.benchmarks.bench_corner_refinement``.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np

from monitor.sim.dataset import generate_intrinsics_dataset
from monitor.sim.presets import camera_preset
from registry.calibrate.intrinsics import run_intrinsics
from registry.core.detect import CornerRefinement
from registry.core.targets import parse_target_spec
from registry.io.images import list_images

TARGETS = ("chessboard:9x6:0.025", "charuco:5x7:0.04:0.02:DICT_6X6_250")
SEEDS = range(10, 16)


def main() -> None:
    info = camera_preset("webcam-640")
    for target in TARGETS:
        spec = parse_target_spec(target)
        errs: dict[str, list[float]] = {r.value: [] for r in CornerRefinement}
        for seed in SEEDS:
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / "set"
                generate_intrinsics_dataset(out, info, spec, 10, seed)
                fx = json.loads((out / "ground_truth.json").read_text())["camera"]["K"][0][0]
                for r in CornerRefinement:
                    run = run_intrinsics(
                        list_images(out), spec, refinement=r, reject_outliers=False
                    )
                    errs[r.value].append((run.solution.K[0, 0] / fx - 1) * 100)
        rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in errs.items()}
        print(
            f"{target}: fx error RMS over {len(SEEDS)} sets: "
            + ", ".join(f"{k} {v:.3f} %" for k, v in rms.items())
            + f"; ratio calwatch/opencv {rms['calwatch'] / rms['opencv']:.2f}"
        )


if __name__ == "__main__":
    main()
