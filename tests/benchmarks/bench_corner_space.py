"""Corner space paired per seed: hand-eye X from corners refined in the image or in undistorted
patches, on the same images and the same reported robot poses.

    python -m tests.benchmarks.bench_corner_space [--seeds 20] [--renderers sim,render2]

For every renderer of :mod:`tests.benchmarks.cross_data` and robot noise level of
``bench_handeye`` (eye-in-hand, calwatch's default options), each seed is solved twice: corners
refined in the distorted image (``detect_target(camera=None)``) and in locally undistorted
patches (``camera=`` the true intrinsics). Printed per cell: the median translation (mm) and
rotation (deg) error of calwatch's X in each corner space, the median over seeds of the per-seed
ratio undistorted / image, and on how many seeds the undistorted X was closer to the truth. The
pairing removes the seed-to-seed spread that dominates an unpaired comparison of medians. Last,
the bias a board-scale error would cause: the mean (and its standard error) over seeds of X's
signed translation error along the camera's optical axis (true minus estimated), per corner space.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from registry.core.handeye import Setup, solve_hand_eye
from tests.benchmarks.bench_handeye import NOISES
from tests.benchmarks.bench_handeye_cross import error_vector
from tests.benchmarks.cross_data import RENDERERS
from tests.registry.core.handeye.scenes import x_error

SPACES = ("image", "undistorted")


def run(renderer: str, seeds: int) -> None:
    # errs[noise][space] = [(mm, deg) per seed]
    errs: dict[tuple[float, float], dict[str, list[tuple[float, float]]]] = {
        n: {s: [] for s in SPACES} for n in NOISES
    }
    z_mm: dict[tuple[float, float], dict[str, list[float]]] = {
        n: {s: [] for s in SPACES} for n in NOISES
    }
    t0 = time.perf_counter()
    name = renderer
    for seed in range(seeds):
        data = RENDERERS[renderer](seed)
        name = data.name
        obs = {"image": data.observations(False), "undistorted": data.observations(True)}
        for level, (sigma_mm, sigma_deg) in enumerate(NOISES):
            rng = np.random.default_rng(9000 + 10 * seed + level)
            poses = list(data.report(rng, sigma_mm, sigma_deg))
            for space in SPACES:
                res = solve_hand_eye(Setup.EYE_IN_HAND, poses, obs[space], camera=data.camera)
                errs[(sigma_mm, sigma_deg)][space].append(x_error(res.transform.matrix, data.X))
                e = error_vector(res.transform.matrix, data.X)  # (rotvec, t in the camera frame)
                z_mm[(sigma_mm, sigma_deg)][space].append(1000.0 * float(e[5]))
        print(f"  {name} seed {seed} done ({time.perf_counter() - t0:.0f} s)", flush=True)
    print(f"\n== {name}: {seeds} seeds paired, {time.perf_counter() - t0:.0f} s")
    print(
        f"{'robot noise':>16} {'':>5} {'image':>9} {'undist':>9} {'med ratio':>10} {'improved':>9}"
    )
    for noise in NOISES:
        img = np.array(errs[noise]["image"])
        und = np.array(errs[noise]["undistorted"])
        for col, label, unit in ((0, "trans", "mm"), (1, "rot", "deg")):
            ratio = und[:, col] / np.maximum(img[:, col], 1e-12)
            better = int(np.sum(und[:, col] < img[:, col]))
            print(
                f"{noise[0]:>6} mm/{noise[1]:<5} deg {label:>5} "
                f"{np.median(img[:, col]):>7.4f}{unit[0]} {np.median(und[:, col]):>7.4f}{unit[0]} "
                f"{np.median(ratio):>10.3f} {better:>4}/{len(ratio)}"
            )
    for noise in NOISES:
        parts = []
        for space in SPACES:
            z = np.array(z_mm[noise][space])
            parts.append(f"{space} {z.mean():+.4f} +- {z.std(ddof=1) / np.sqrt(len(z)):.4f}")
        print(
            f"{noise[0]:>6} mm/{noise[1]:<5} deg: mean error along the optical axis (mm): "
            + ", ".join(parts)
        )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--renderers", default=",".join(RENDERERS))
    args = parser.parse_args()
    for renderer in args.renderers.split(","):
        run(renderer, args.seeds)


if __name__ == "__main__":
    main()
