"""Benchmark: one 2448x2048 distorted ChArUco frame, total time and its split.

Run: ``python -m tests.benchmarks.bench_render``. Baseline measured in the same run: one
``cv2.remap`` of a 2448x2048 grey frame through the camera's undistortion maps (the cheapest
possible "render" of that size), and one PNG encode of the result.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from monitor.sim.render import (
    Placement,
    RayMap,
    RenderSettings,
    RenderTimings,
    make_background,
    render_scene,
)
from monitor.sim.textures import make_texture
from registry.core.camera import CameraModel
from registry.core.frames import FramedTransform
from registry.core.rotations import R_from_rotvec
from registry.core.targets import parse_target_spec


def main() -> None:
    cam = CameraModel(
        np.array([[2450.0, 0, 1221.3], [0, 2452.0, 1027.8], [0, 0, 1]]),
        np.array([-0.21, 0.15, 0.0004, -0.0003, -0.05]),
        (2448, 2048),
    )
    spec = parse_target_spec("charuco:12x9:0.03:0.022:DICT_5X5_250")
    T = np.eye(4)
    T[:3, :3] = R_from_rotvec(np.array([0.35, -0.3, 0.1]))
    T[:3, 3] = (-0.17, -0.13, 0.62)
    placement = Placement(make_texture(spec), FramedTransform("cam", "target", T))
    rng = np.random.default_rng(1)
    settings = RenderSettings(
        blur_sigma_px=0.7, read_noise_dn=1.5, shot_gain_e_per_dn=6.0, vignetting=0.2
    )
    bg = make_background(cam.image_size, rng)

    t0 = time.perf_counter()
    rays = RayMap.for_camera(cam)
    t_rays = time.perf_counter() - t0

    runs = []
    cpu0 = time.process_time()
    for _ in range(3):
        tm = RenderTimings()
        img = render_scene(
            cam, [placement], settings=settings, rng=rng, background=bg, rays=rays, timings=tm
        )
        runs.append(tm)
    best = min(runs, key=lambda t: t.total)
    cpu = (time.process_time() - cpu0) / 3

    m1, m2 = cv2.initUndistortRectifyMap(
        cam.K, cam.dist, np.eye(3), cam.K, cam.image_size, cv2.CV_32FC1
    )
    t0 = time.perf_counter()
    for _ in range(3):
        cv2.remap(img, m1, m2, cv2.INTER_LINEAR)
    t_remap = (time.perf_counter() - t0) / 3
    t0 = time.perf_counter()
    cv2.imencode(".png", img)
    t_png = time.perf_counter() - t0

    print(
        "frame 2448x2048 ChArUco 12x9, radtan k1=-0.21, supersample "
        f"{settings.rays_per_edge_pixel(cam.image_size)}"
    )
    print(f"ray map (once per camera)  {t_rays:7.3f} s   {t_rays / t_remap:8.1f} x remap")
    print(f"render total (best of 3)   {best.total:7.3f} s   {best.total / t_remap:8.1f} x remap")
    print(f"render CPU time (mean)     {cpu:7.3f} s   (wall time depends on the machine's load)")
    print(f"  mapping                  {best.mapping:7.3f} s")
    print(f"  sampling                 {best.sampling:7.3f} s")
    print(f"  blur/light/noise/uint8   {best.finishing:7.3f} s")
    print(f"first frame incl. ray map  {t_rays + best.total:7.3f} s")
    print(f"baseline cv2.remap         {t_remap:7.3f} s   1.0 x")
    print(f"PNG encode (for scale)     {t_png:7.3f} s   {t_png / t_remap:8.1f} x remap")


if __name__ == "__main__":
    main()
