"""How well each camera's view of the demo's 240 mm board resolves the focal scale: the scene to
prove that ``monitor reanchor`` refuses a lens change of +1 % focal length.

Per camera: the virtual cell (``default_cell``: the board's face 0.6 m away, tilted ~25 deg), a
reference of ``--ref-frames`` frames and a measurement of ``--frames`` frames, both with the
focal scale fitted (``registry.core.focal_scale``) as commissioning and re-anchoring do: the
1-sigma of their difference (what ``lens_change`` compares with its 3-sigma and 0.5 % limits),
the change measured at focal x1.000 and at x1.01 (the registered K unchanged), and the render
time per frame (what a test on that camera pays). Cameras: the presets ``webcam-640``,
``industrial-1280`` (``sim:demo-1280``), ``industrial-5mp`` and three in between.

Run: ``nice -n 10 .venv/bin/python -m tests.benchmarks.bench_focal_scale [--seeds 2]
[--ref-frames 4] [--frames 2] [--cameras NAME,...]``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from monitor.sim.cell import Fault, FaultKind, ManualClock
from monitor.sim.presets import CAMERA_PRESETS, default_cell
from registry.core.camera import CameraModel
from registry.core.fiducial_check import measure_with_focal_scale
from registry.core.fiducial_kinds import parse_fiducial_spec
from tests.monitor.reanchorkit import BOARD

HOUR_NS = 3_600_000_000_000
DIST = np.array([-0.12, 0.10, 0.0002, -0.0001, -0.03])


def _camera(w: int, h: int, f: float) -> CameraModel:
    K = np.array([[f, 0.0, w / 2 + 2.6], [0.0, f * 1.0003, h / 2 - 2.8], [0.0, 0.0, 1.0]])
    return CameraModel(K, DIST, (w, h))


EXTRA = {
    "1280x960-f1100": _camera(1280, 960, 1100.0),
    "1920x1200-f1365": _camera(1920, 1200, 1365.0),
    "1920x1200-f2048": _camera(1920, 1200, 2048.0),
}
CAMERAS = ["webcam-640", "1280x960-f1100", "industrial-1280", "1920x1200-f1365"]
CAMERAS += ["1920x1200-f2048", "industrial-5mp"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--ref-frames", type=int, default=4)
    ap.add_argument("--frames", type=int, default=2)
    ap.add_argument("--cameras", default=",".join(CAMERAS))
    args = ap.parse_args()
    for name, cam in EXTRA.items():
        CAMERA_PRESETS.setdefault(name, ("sim", "sim", cam))
    fid = parse_fiducial_spec(BOARD)
    print(
        "camera | f px | sigma of the difference | 3 sigma | change at x1.000 | at x1.01 | s/frame"
    )
    for name in args.cameras.split(","):
        sig, still, longer, secs = [], [], [], []
        for seed in range(args.seeds):
            clock = ManualClock(1_800_000_000_000_000_000)
            cell = default_cell(clock, np.random.default_rng(seed), preset=name, fiducial=BOARD)
            K = cell.camera.intrinsics
            cell.render(clock())  # the ray map, once per camera
            t0 = time.perf_counter()
            ref_frames = [cell.render(clock()) for _ in range(args.ref_frames)]
            secs.append((time.perf_counter() - t0) / args.ref_frames)
            ref, s_ref = measure_with_focal_scale(ref_frames, fid, K)
            now = [cell.render(clock()) for _ in range(args.frames)]
            _, s_now = measure_with_focal_scale(now, fid, K, ref.T)
            cell.faults.append(
                Fault(FaultKind.THERMAL_DRIFT, clock() - HOUR_NS, None, ppm_per_hour=1e4)
            )
            lens = [cell.render(clock()) for _ in range(args.frames)]
            _, s_lens = measure_with_focal_scale(lens, fid, K, ref.T)
            sig.append(math.hypot(s_ref.sigma, s_now.sigma))
            still.append(s_now.scale - s_ref.scale)
            longer.append(s_lens.scale - s_ref.scale)
        w, h = K.image_size
        s = float(np.median(sig))
        print(
            f"{name} ({w}x{h}) | {K.fx:.0f} | {100 * s:.3f} % | {300 * s:.2f} % | "
            f"{100 * np.mean(still):+.3f} % | {100 * np.mean(longer):+.2f} % (min "
            f"{100 * np.min(longer):+.2f}) | {np.median(secs):.2f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
