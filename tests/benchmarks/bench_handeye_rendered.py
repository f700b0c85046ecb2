"""Hand-eye accuracy on rendered virtual-cell images (monitor.sim renderer + calwatch detector).

    python -m tests.benchmarks.bench_handeye_rendered [--seeds 30] [--views 20]
        [--corner-refinement opencv|calwatch]

Per seed: the sim's rig (random known X), 20 robot poses that see the ChArUco board, rendered
views (blur, read and shot noise, vignetting) of the webcam-640 preset, corners detected by
registry.core.detect, PnP by observation_from_corners. The same images serve both robot noise
levels (robot noise does not change the images). Pixel noise is whatever the renderer and the
detector produce (``--corner-refinement``, default the library's). Robot noise is estimated
from the data by default (``--noise stated|pinned``: the truth as prior / pinned). Prints the
median error of every OpenCV method, the best of them, calwatch's selected X and the bound
predicted by the refinement's covariance, as ratios, and the sigma honesty (see bench_handeye).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from monitor.sim.dataset import dataset_settings
from monitor.sim.presets import camera_preset
from monitor.sim.render import Placement, RayMap, make_background, render_scene
from monitor.sim.robot import add_pose_noise, make_rig, sample_poses
from monitor.sim.textures import make_texture
from registry.core.detect import CornerRefinement, detect_target
from registry.core.handeye import Setup, observation_from_corners, solve_hand_eye
from registry.core.targets import parse_target_spec
from tests.benchmarks.bench_handeye import NOISES, collect, noise_kwargs, print_table

TARGET = "charuco:7x5:0.03:0.022:DICT_5X5_100"


def run(setup: Setup, seeds: int, n_views: int, refinement: CornerRefinement, mode: str) -> None:
    sim_setup = setup
    spec = parse_target_spec(TARGET)
    errs: dict[tuple[float, float], dict[str, list[tuple[float, float]]]] = {n: {} for n in NOISES}
    sigmas = []
    t0 = time.perf_counter()
    for seed in range(seeds):
        rng = np.random.default_rng(2000 + seed)
        cam = camera_preset("webcam-640", mount=sim_setup).intrinsics
        rig = make_rig(sim_setup, rng)
        poses = sample_poses(rig, cam, spec, n_views, rng)
        rays, bg, tex = (
            RayMap.for_camera(cam),
            make_background(cam.image_size, rng),
            make_texture(spec),
        )
        observations = []
        for pose in poses:
            img = render_scene(
                cam,
                [Placement(tex, rig.T_cam_target(pose))],
                settings=dataset_settings(),
                rng=rng,
                background=bg,
                rays=rays,
            )
            det = detect_target(img, spec, refinement=refinement)
            observations.append(observation_from_corners(det.image_points, det.object_points, cam))
        for sigma_mm, sigma_deg in NOISES:
            samples = add_pose_noise(
                poses, rng, noise_m=sigma_mm * 1e-3, noise_rad=np.radians(sigma_deg)
            )
            res = solve_hand_eye(
                setup,
                [s.reported for s in samples],
                observations,
                camera=cam,
                **noise_kwargs(mode, sigma_mm, sigma_deg),  # type: ignore[arg-type]
            )
            if res.refinement is not None:
                sigmas.append(res.refinement.pixel_sigma_px)
            collect(errs[(sigma_mm, sigma_deg)], res, rig.X.matrix, np.random.default_rng(seed))
    print(
        f"\n{setup.value}: {seeds} seeds x {n_views} rendered views ({refinement.value} corner "
        f"refinement) in "
        f"{time.perf_counter() - t0:.0f} s; corner noise from the PnP residuals: median "
        f"{np.median(sigmas):.3f} px"
    )
    for (sigma_mm, sigma_deg), e in errs.items():
        print_table(
            f"{setup.value} rendered, robot noise {sigma_mm} mm / {sigma_deg} deg, {mode} noise", e
        )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=30)
    parser.add_argument("--views", type=int, default=20)
    parser.add_argument(
        "--corner-refinement",
        choices=[r.value for r in CornerRefinement],
        default=CornerRefinement.OPENCV.value,
    )
    parser.add_argument("--noise", choices=["default", "stated", "pinned"], default="default")
    args = parser.parse_args()
    for setup in Setup:
        run(setup, args.seeds, args.views, CornerRefinement(args.corner_refinement), args.noise)


if __name__ == "__main__":
    main()
