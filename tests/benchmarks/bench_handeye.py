"""Hand-eye accuracy and speed on synthetic virtual-cell-like scenes.

    python -m tests.benchmarks.bench_handeye [--seeds 30]

For each setup and robot noise level (0.05 mm/0.01 deg and 0.5 mm/0.1 deg), 20 poses, 0.15 px
corner noise, with the robot noise estimated from the data (default options; ``--noise stated``
states the truth as the prior, ``--noise pinned`` pins it): the median rotation and
translation error of every OpenCV method, the best of them (the method with the lowest median,
chosen with hindsight) and calwatch's selected X, as ratios to the best method. Beside them,
``bound``: the median error predicted by the bundle
adjustment's covariance of X (the Cramér-Rao bound when the noise model is right; sampled
from each seed's covariance). No unbiased estimator's median can go much below it, so
``bound / best`` is the most any method could gain over the best OpenCV method on that data,
and ``calwatch / bound`` near 1 says the refinement gets all of it; it is also
median(error) / median(predicted error), the honesty of the registered sigma, printed with how
many seeds have the true X inside the predicted 95 % ellipsoid. Then the time of one full
solve_hand_eye (7 methods + leave-one-out + diagnostics + refinement) next to a baseline
measured in the same run: one cv2.calibrateHandEye (PARK) call on the same 20 poses.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from registry.core.handeye import HandEyeResult, RobotNoise, Setup, solve_hand_eye
from registry.core.handeye.methods import run_methods
from registry.core.handeye.model import robot_side
from registry.core.handeye.opencv_adapter import Method, solve_ax_xb
from registry.core.handeye.projection import pack_corners
from registry.core.handeye.refine import refine
from tests.registry.core.handeye.scenes import Array, make_scene, x_error

NOISES = ((0.05, 0.01), (0.5, 0.1))


BOUND_SAMPLES = 2000
"""Draws from each seed's covariance of X for the ``bound`` row."""
CHI2_6_95 = 12.592
"""95 % quantile of chi-square with 6 degrees of freedom (the 95 % ellipsoid of X)."""
EXACT_K = [0.0] * 9
"""The simulated camera is known exactly: no intrinsics share in X's sigma."""


def mahalanobis2(X_est: Array, X_true: Array, cov: Array) -> float:
    """z^T C^-1 z for the right perturbation z with ``X_true = X_est @ exp(z)``."""
    R = X_est[:3, :3]
    z = np.concatenate(
        [
            Rotation.from_matrix(R.T @ X_true[:3, :3]).as_rotvec(),
            R.T @ (X_true[:3, 3] - X_est[:3, 3]),
        ]
    )
    return float(z @ np.linalg.solve(cov, z))


def noise_kwargs(mode: str, sigma_mm: float, sigma_deg: float) -> dict[str, object]:
    """solve_hand_eye options for ``mode``: ``default`` (estimated from the data, default
    prior), ``stated`` (the true noise as the prior), ``pinned`` (the true noise, pinned)."""
    if mode == "default":
        return {"intrinsics_std": EXACT_K}
    return {
        "intrinsics_std": EXACT_K,
        "robot_noise": RobotNoise(sigma_mm, sigma_deg),
        "pin_robot_noise": mode == "pinned",
    }


def print_table(title: str, errs: dict[str, list[tuple[float, float]]]) -> None:
    """Median errors per method, the best method (hindsight), the bound and calwatch's ratios."""
    med = {k: np.median(np.array(v), axis=0) for k, v in errs.items() if k != "d2"}
    methods = [m.value for m in Method if m.value in med]
    best_t = min(methods, key=lambda m: med[m][0])
    best_r = min(methods, key=lambda m: med[m][1])
    print(f"\n{title}")
    print(f"  {'method':<12} {'median mm':>10} {'median deg':>11} {'n':>6}")
    for name in [*methods, "calwatch", "bound"]:
        if name in med:
            t, r = med[name]
            print(f"  {name:<12} {t:10.4f} {r:11.5f} {len(errs[name]):6d}")
    cw_t, cw_r = med["calwatch"]
    print(
        f"  best method: translation {best_t} {med[best_t][0]:.4f} mm, rotation {best_r} "
        f"{med[best_r][1]:.5f} deg"
    )
    print(
        f"  calwatch / best: translation {cw_t / med[best_t][0]:.2f}, "
        f"rotation {cw_r / med[best_r][1]:.2f}"
    )
    if "bound" in med:
        b_t, b_r = med["bound"]
        print(
            f"  bound / best:    translation {b_t / med[best_t][0]:.2f}, "
            f"rotation {b_r / med[best_r][1]:.2f}"
        )
        print(f"  calwatch / bound: translation {cw_t / b_t:.2f}, rotation {cw_r / b_r:.2f}")
    if errs.get("d2"):
        d2 = np.array([v[0] for v in errs["d2"]])
        print(
            f"  sigma honesty: median(error)/median(predicted) translation {cw_t / b_t:.2f}, "
            f"rotation {cw_r / b_r:.2f}; inside the 95 % ellipsoid {np.sum(d2 < CHI2_6_95)} of "
            f"{len(d2)} seeds; mean Mahalanobis^2 {np.mean(d2):.1f} (6 if honest)"
        )


def collect(
    errs: dict[str, list[tuple[float, float]]],
    res: HandEyeResult,
    X: Array,
    rng: np.random.Generator | None = None,
) -> None:
    """Add each method's and calwatch's (mm, deg) error against the true ``X`` to ``errs``, and
    draws of the error predicted by the refinement's covariance to ``errs["bound"]``."""
    for m in res.methods:
        if m.transform is not None:
            errs.setdefault(m.method, []).append(x_error(m.transform.matrix, X))
    errs.setdefault("calwatch", []).append(x_error(res.transform.matrix, X))
    if res.refinement is not None and res.selected.method == "refined":
        cov = np.array(res.refinement.x_covariance)
        errs.setdefault("d2", []).append((mahalanobis2(res.transform.matrix, X, cov), 0.0))
    if res.refinement is not None:
        z = (rng or np.random.default_rng(0)).multivariate_normal(
            np.zeros(6), np.array(res.refinement.x_covariance), BOUND_SAMPLES
        )
        mm = 1000.0 * np.linalg.norm(z[:, 3:], axis=1)
        deg = np.degrees(np.linalg.norm(z[:, :3], axis=1))
        errs.setdefault("bound", []).extend(zip(mm.tolist(), deg.tolist(), strict=True))


def accuracy(setup: Setup, sigma_mm: float, sigma_deg: float, seeds: int, mode: str) -> None:
    errs: dict[str, list[tuple[float, float]]] = {}
    for seed in range(seeds):
        sc = make_scene(
            np.random.default_rng(1000 + seed),
            setup,
            20,
            pixel_sigma_px=0.15,
            robot_sigma_mm=sigma_mm,
            robot_sigma_deg=sigma_deg,
        )
        res = solve_hand_eye(
            setup,
            sc.T_base_flange,
            sc.observations,
            camera=sc.camera,
            **noise_kwargs(mode, sigma_mm, sigma_deg),  # type: ignore[arg-type]
        )
        collect(errs, res, sc.X, np.random.default_rng(seed))
    print_table(
        f"{setup.value}, robot noise {sigma_mm} mm / {sigma_deg} deg, {seeds} seeds, {mode} noise",
        errs,
    )


def _clock(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median wall and CPU seconds of ``fn`` (CPU time is robust to other load on the box)."""
    wall, cpu = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall)), float(np.median(cpu))


def timing(repeats: int) -> None:
    sc = make_scene(np.random.default_rng(5), Setup.EYE_IN_HAND, 20)
    A = robot_side(Setup.EYE_IN_HAND, sc.T_base_flange)
    B = np.array([o.T_cam_target for o in sc.observations])
    corners = pack_corners(sc.observations)
    n_corners = len(corners.uv)
    noise = RobotNoise(0.05, 0.01)
    base_w, base_c = _clock(lambda: solve_ax_xb(A, B, Method.PARK), repeats * 10)
    start = run_methods(A, B, sc.camera, corners)[1]
    assert start.X is not None and start.Y is not None
    X0, Y0 = start.X, start.Y
    rows = [
        ("7 OpenCV methods + residuals", lambda: run_methods(A, B, sc.camera, corners)),
        (
            "refinement (bundle adjustment)",
            lambda: refine(sc.setup, sc.T_base_flange, X0, Y0, sc.camera, corners, noise, 0.15),
        ),
        (
            "solve_hand_eye (all of it)",
            lambda: solve_hand_eye(
                Setup.EYE_IN_HAND,
                sc.T_base_flange,
                sc.observations,
                camera=sc.camera,
                robot_noise=noise,
            ),
        ),
    ]
    print(f"\ntiming, 20 poses, {n_corners} corners, median of {repeats} (wall / CPU):")
    print(
        f"  {'baseline: one cv2.calibrateHandEye PARK':<42} {base_w * 1e3:8.2f} ms "
        f"{base_c * 1e3:8.2f} ms   1x"
    )
    for name, fn in rows:
        w, c = _clock(fn, repeats)
        print(f"  {name:<42} {w * 1e3:8.2f} ms {c * 1e3:8.2f} ms {c / base_c:5.0f}x")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--timing-only", action="store_true")
    parser.add_argument(
        "--noise",
        choices=["default", "stated", "pinned"],
        default="default",
        help="robot noise: estimated with the default prior, the truth stated as the prior, or "
        "the truth pinned",
    )
    args = parser.parse_args()
    if not args.timing_only:
        for setup in Setup:
            for sigma_mm, sigma_deg in NOISES:
                accuracy(setup, sigma_mm, sigma_deg, args.seeds, args.noise)
    timing(args.repeats)


if __name__ == "__main__":
    main()
