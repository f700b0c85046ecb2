"""Pick-log storage benchmark: bytes per pick and per day under each frame policy.

    python -m tests.benchmarks.bench_storage [--picks N] [--failed-every K]

For a 640x480 and a 5 MP (2448x2048) camera of the virtual cell (frames rendered by
``monitor.sim``: textured background, blur, sensor noise, so PNG/JPEG compress as real frames
do, not as noise or flat images), each log format (PNG, JPEG) and each frame policy, N picks with
one failed pick in K (default 50: 2 %) are written to MCAP by the real ``PickLogger``; the bytes
of the finished files per pick, per day at 1 pick/s, and the days that a 1 TB disk holds under
the default size budget (``[picklog]`` defaults: the smaller of retention_disk_fraction of the
disk and the disk less retention_min_free_bytes) are printed. The baseline of every ratio is the
``all`` policy (every frame kept, the log before issue 15) measured in the same run.

Target (issue 15): >= 90 days on 1 TB by default for the 5 MP camera at 1 pick/s, 2 % failed.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from prometheus_client import CollectorRegistry

from monitor.config import PickLogSettings
from monitor.picklog import CalibrationSet, FrameFormat, Pick, PickLogger, PickOutcome
from monitor.picklog.frame_policy import FramePolicy, FramePreset
from monitor.sim.cell import ManualClock, VirtualCell
from monitor.sim.presets import default_cell
from registry.core.frames import FramedTransform

DISK_BYTES = 10**12  # 1 TB
PICKS_PER_DAY = 86_400  # 1 pick/s
T0_NS = 1_800_000_000_000_000_000
CAMERAS = {"640x480": "webcam-640", "5 MP": "industrial-5mp"}


@dataclass(frozen=True)
class Scene:
    cell: VirtualCell
    cal: CalibrationSet
    frames: list[np.ndarray]


def make_scene(preset: str, n_frames: int) -> Scene:
    clock = ManualClock(T0_NS)
    cell = default_cell(clock, np.random.default_rng(7), preset=preset)
    frames = [cell.render(clock.advance(1.0)) for _ in range(n_frames)]
    cam = cell.camera.intrinsics
    cal = CalibrationSet(
        cell.camera.serial,
        cam.K,
        cam.dist,
        cam.image_size,
        cell.rig.X,
        {"intrinsics": 1, "hand-eye": 1},
        lens=cell.camera.lens,
    )
    return Scene(cell, cal, frames)


def make_pick(scene: Scene, i: int, failed: bool) -> Pick:
    obj = scene.cell.objects[i % len(scene.cell.objects)]
    uv = scene.cell.keypoints_px(obj, T0_NS)
    T_cam_obj = scene.cell.T_base_cam_at(T0_NS).inverse() @ obj.T_base_obj
    return Pick(
        pick_id=f"bench-{i:07d}",
        time_ns=T0_NS + i * 1_000_000_000,
        camera_serial=scene.cal.camera_serial,
        T_cam_obj=FramedTransform("cam", "obj", T_cam_obj.matrix),
        frame=scene.frames[i % len(scene.frames)],
        uv_px=uv,
        P_obj=obj.keypoints_obj,
        inliers=len(uv),
        reprojection_rms_px=0.21,
        outcome=PickOutcome.MISS if failed else PickOutcome.SUCCESS,
        application={"job": "bench", "bin": i % 4},
        part=obj.name,
    )


def bytes_per_pick(
    scene: Scene, fmt: FrameFormat, policy: FramePolicy, n: int, failed_every: int
) -> float:
    """Write ``n`` picks through the real logger; bytes of the finished files per pick."""
    with tempfile.TemporaryDirectory(prefix="bench-storage-") as tmp:
        d = Path(tmp)
        clock = ManualClock(T0_NS + n * 1_000_000_000)
        with PickLogger(
            d,
            [scene.cal],
            registry=CollectorRegistry(),
            frame_format=fmt,
            frame_policy=policy,
            max_queued_frames=n + 1,  # the frames are shared arrays: nothing to bound here
            max_queued_picks=n + 1,
            max_frame_wait_s=None,
            clock=clock,
        ) as lg:
            for i in range(n):
                while lg.queue_depth > 4:  # a steady 1 pick/s cell never overloads the log
                    time.sleep(0.005)
                lg.log(make_pick(scene, i, failed=i % failed_every == 0))
        return sum(p.stat().st_size for p in d.glob("*.mcap")) / n


def policies(every_n: int) -> dict[str, FramePolicy]:
    default = PickLogSettings().frames()
    return {
        "all": FramePolicy(FramePreset.ALL),
        "failed": FramePolicy(FramePreset.FAILED),
        f"failed+every-{every_n} (full size)": FramePolicy(
            FramePreset.FAILED_EVERY_N, every_n=every_n
        ),
        f"default ({default.preset.value}, N={default.every_n}, successes "
        f"{(default.success_format or FrameFormat.PNG).value} x{default.success_scale:g})": default,
        "none": FramePolicy(FramePreset.NONE),
    }


def default_budget_bytes(disk_bytes: int) -> int:
    s = PickLogSettings()

    @dataclass(frozen=True)
    class Empty:
        total: int
        free: int

    budget = s.retention().budget_bytes(0, Empty(disk_bytes, disk_bytes))
    assert budget is not None
    return budget


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--picks", type=int, default=500, help="picks written per run")
    ap.add_argument("--failed-every", type=int, default=50, help="one failed pick in K")
    ap.add_argument("--frames", type=int, default=4, help="distinct rendered frames per camera")
    args = ap.parse_args()
    budget = default_budget_bytes(DISK_BYTES)
    every_n = PickLogSettings().frame_every_n
    print(
        f"{args.picks} picks per run, 1 in {args.failed_every} failed; 1 pick/s; default budget "
        f"on a 1 TB disk: {budget / 1e9:.0f} GB"
    )
    print(
        f"{'camera':8} {'format':6} {'policy':52} {'kB/pick':>9} {'GB/day':>8} "
        f"{'days/1TB':>9} {'vs all':>7}"
    )
    for label, preset in CAMERAS.items():
        t = time.perf_counter()
        scene = make_scene(preset, args.frames)
        size = "x".join(map(str, scene.cal.image_size_px))
        png = len(cv2.imencode(".png", scene.frames[0], [cv2.IMWRITE_PNG_COMPRESSION, 1])[1])
        print(
            f"# {label} ({size}): rendered {args.frames} frames in "
            f"{time.perf_counter() - t:.1f} s; one frame as PNG: {png / 1e3:.0f} kB"
        )
        for fmt in FrameFormat:
            base = None
            for name, policy in policies(every_n).items():
                per_pick = bytes_per_pick(scene, fmt, policy, args.picks, args.failed_every)
                base = base or per_pick
                per_day = per_pick * PICKS_PER_DAY
                print(
                    f"{label:8} {fmt.value:6} {name:52} {per_pick / 1e3:9.1f} "
                    f"{per_day / 1e9:8.2f} {budget / per_day:9.1f} {per_pick / base:7.3f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
