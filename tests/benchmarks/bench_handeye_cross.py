"""Hand-eye on two independent renderers: calwatch (default options) against every OpenCV method.

    python -m tests.benchmarks.bench_handeye_cross [--seeds 40] [--renderers sim,render2]
        [--intrinsics exact|calibrated]

Renderers: the virtual cell (``monitor.sim``: webcam-640, ChArUco 7x5 30/22 mm, 20 views) and the
second, independent renderer ``tests.render2`` (strong radtan k1 = -0.35, ChArUco 9x6 25/18 mm
DICT_4X4_50 legacy, 18 views, poses as KUKA rows in mm/deg); see ``tests/benchmarks/cross_data``.
Eye-in-hand; per renderer and robot noise level (0.05 mm / 0.01 deg and 0.5 mm / 0.1 deg) the
median rotation and translation error of calwatch's ``solve_hand_eye`` with *default options* (no
noise stated; the true intrinsics given as exact), of each OpenCV method, the best single method
(lowest median, with hindsight), the bound (the median error the refinement's covariance predicts;
see ``bench_handeye``), calwatch/best and calwatch/bound; then whether calwatch's covariance tells
the truth: median(error) / median(predicted) (the target's statistic, = calwatch/bound), per seed
|error| / the median |error| that seed's covariance predicts (an honest covariance gives a median
of 1.00 over seeds whatever its shape), the older median(|error| / sqrt(trace C)) next to the value
an honest C of each seed's shape gives (~0.89 for an isotropic sigma, lower for an elongated one,
down to 0.67 for one dominant axis: that figure alone can read an honest sigma as cautious), the
fraction of seeds whose error lies inside the 95 % ellipsoid (6-dof chi-square 12.59) and the mean
Mahalanobis^2 (honest 6). Each cell ends with the ratios the targets are stated in and their
bootstrap standard errors over the seeds (the best method re-chosen with hindsight in every
resample), and the seeds on which calwatch beat that method; the run ends with one summary table of
every cell. With 20 seeds a median ratio scatters by ~0.1, so the default is 40 (~11 min here): a
ratio within one standard error of its target is not a miss the data can show.
Corners are refined in the image, as ``calibrate hand-eye`` does by default; ``--corner-space
undistorted`` refines them in locally undistorted patches (``detect_target(..., camera=...)``,
the CLI's ``--corner-space undistorted``).
``--intrinsics calibrated`` calibrates the intrinsics with calwatch (``solve_intrinsics``, the
true model's coefficient count) from the *same* images' corners, PnPs every view with them and
passes their stored full covariance into the solve, as ``calibrate hand-eye`` does after
``calibrate intrinsics --register``: the error then contains the intrinsics' error, and the
honesty lines say whether the sigma with the stored covariance covers it (the exact-K default
measures the rest of the sigma alone).
Rendered images are cached on disk (``$CALWATCH_BENCH_CACHE``, default
~/.cache/calwatch-bench): a rerun only detects and solves.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel
from registry.core.distortion import DistortionModel
from registry.core.handeye import (
    HandEyeResult,
    Setup,
    ViewObservation,
    observation_from_corners,
    solve_hand_eye,
)
from registry.core.intrinsics import ViewPoints, solve_intrinsics
from tests.benchmarks.bench_handeye import BOUND_SAMPLES, NOISES, collect, print_table
from tests.benchmarks.cross_data import RENDERERS, CrossSet

Arr = NDArray[np.float64]
CHI2_6_95 = 12.592
CHI2_6_99 = 16.812
BOOTSTRAP = 2000
"""Resamples of the seeds for the standard errors of the ratios."""


def error_vector(X_est: Arr, X_true: Arr) -> Arr:
    """The right perturbation ``(rotvec, t)`` (rad, m) with ``X_true = X_est @ exp``: the
    parameterisation of the refinement's ``x_covariance``."""
    R = X_est[:3, :3].T @ X_true[:3, :3]
    ang = np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    rv = w * (0.5 * ang / np.sin(ang)) if ang > 1e-12 else 0.5 * w
    return np.concatenate([rv, X_est[:3, :3].T @ (X_true[:3, 3] - X_est[:3, 3])])


HONEST_DRAWS = 4000
"""Draws from each seed's covariance for the error it predicts (the per-seed honest values)."""


@dataclass
class Honesty:
    """Per seed: |error| / the median |error| the covariance C predicts (an honest C gives a
    median of exactly 1 over seeds, whatever its shape), the older |error| / sqrt(trace C) with
    the value an honest C of that shape gives (0.89 only for an isotropic 3-D sigma; towards
    0.67 for one dominant axis), for rotation and translation, and the 6-dof Mahalanobis
    distance squared of the error under C."""

    z_rot: list[float] = field(default_factory=list)
    z_trans: list[float] = field(default_factory=list)
    trace_rot: list[float] = field(default_factory=list)
    trace_trans: list[float] = field(default_factory=list)
    trace_honest_rot: list[float] = field(default_factory=list)
    trace_honest_trans: list[float] = field(default_factory=list)
    maha2: list[float] = field(default_factory=list)

    def add(self, res: HandEyeResult, X_true: Arr, rng: np.random.Generator) -> None:
        if res.refinement is None or res.selected.method != "refined":
            return  # no covariance for a closed-form selection
        C = np.array(res.refinement.x_covariance)
        e = error_vector(res.transform.matrix, X_true)
        draws = rng.multivariate_normal(np.zeros(6), C, HONEST_DRAWS)
        for sl, z, tr, honest in (
            (slice(0, 3), self.z_rot, self.trace_rot, self.trace_honest_rot),
            (slice(3, 6), self.z_trans, self.trace_trans, self.trace_honest_trans),
        ):
            predicted = np.linalg.norm(draws[:, sl], axis=1)
            scale = np.sqrt(np.trace(C[sl, sl]))
            z.append(float(np.linalg.norm(e[sl]) / np.median(predicted)))
            tr.append(float(np.linalg.norm(e[sl]) / scale))
            honest.append(float(np.median(predicted) / scale))
        self.maha2.append(float(e @ np.linalg.solve(C, e)))

    def print(self, errs: dict[str, list[tuple[float, float]]]) -> None:
        n = len(self.maha2)
        if n == 0:
            print("  honesty: calwatch never selected the refined X (no covariance)")
            return
        cw = np.median(np.array(errs["calwatch"]), axis=0)
        bound = np.median(np.array(errs["bound"]), axis=0)
        inside = np.mean(np.array(self.maha2) <= CHI2_6_95)
        print(
            f"  honesty ({n} seeds with a covariance): median |e|/predicted median |e| rotation "
            f"{np.median(self.z_rot):.2f}, translation {np.median(self.z_trans):.2f} "
            "(honest 1.00)"
        )
        print(
            f"  median |e|/sqrt(trace C): rotation {np.median(self.trace_rot):.2f} (honest for "
            f"these covariances {np.median(self.trace_honest_rot):.2f}), translation "
            f"{np.median(self.trace_trans):.2f} (honest {np.median(self.trace_honest_trans):.2f})"
        )
        print(
            f"  median(error)/median(predicted): rotation {cw[1] / bound[1]:.2f}, "
            f"translation {cw[0] / bound[0]:.2f}; inside the 95 % ellipsoid: {inside:.0%}; "
            f"mean Mahalanobis^2 {np.mean(self.maha2):.2f} (honest 6)"
        )


@dataclass
class Cell:
    """Per seed of one renderer x noise level: (mm, deg) error of every method and of calwatch,
    draws of the error the refinement's covariance predicts (for the bound)."""

    methods: list[dict[str, tuple[float, float]]] = field(default_factory=list)
    calwatch: list[tuple[float, float]] = field(default_factory=list)
    bound: list[Arr] = field(default_factory=list)

    def add(self, res: HandEyeResult, errs: dict[str, list[tuple[float, float]]]) -> None:
        """The seed ``collect`` just added to ``errs`` (its last entries)."""
        self.methods.append(
            {m.method: errs[m.method][-1] for m in res.methods if m.transform is not None}
        )
        self.calwatch.append(errs["calwatch"][-1])
        n = BOUND_SAMPLES if res.refinement is not None else 0
        self.bound.append(np.array(errs["bound"][len(errs["bound"]) - n :]).reshape(-1, 2))

    def ratios(self, idx: NDArray[np.intp]) -> Arr:
        """(calwatch/best t, r, calwatch/bound t, r) over the seeds ``idx``."""
        cw = np.median(np.array(self.calwatch)[idx], axis=0)
        names = {k for m in self.methods for k in m}
        med = []
        for k in names:
            v = [self.methods[i][k] for i in idx if k in self.methods[i]]
            if len(v) >= len(idx) // 2:
                med.append(np.median(np.array(v), axis=0))
        best = np.min(np.array(med), axis=0)
        bound = np.median(np.concatenate([self.bound[i] for i in idx]), axis=0)
        return np.concatenate([cw / best, cw / bound])

    def summary(self, rng: np.random.Generator) -> tuple[Arr, Arr]:
        """The four ratios on every seed and their bootstrap standard errors."""
        n = len(self.calwatch)
        full = self.ratios(np.arange(n))
        boot = np.array([self.ratios(rng.integers(0, n, n)) for _ in range(BOOTSTRAP)])
        return full, boot.std(axis=0, ddof=1)

    def wins(self) -> tuple[int, int, int]:
        """Seeds on which calwatch beat the best method by median (translation, rotation)."""
        names = {k for m in self.methods for k in m}
        med = {k: np.median([m[k] for m in self.methods if k in m], axis=0) for k in names}
        bt = min(med, key=lambda k: med[k][0])
        br = min(med, key=lambda k: med[k][1])
        cw = self.calwatch
        t = sum(c[0] < m[bt][0] for c, m in zip(cw, self.methods, strict=True) if bt in m)
        r = sum(c[1] < m[br][1] for c, m in zip(cw, self.methods, strict=True) if br in m)
        return t, r, len(cw)


SummaryRow = tuple[str, Arr, Arr, "Honesty", tuple[int, int, int]]


def calibrated(
    data: CrossSet, obs: list[ViewObservation | None]
) -> tuple[CameraModel, Arr, list[ViewObservation | None]]:
    """Intrinsics calibrated by calwatch from the views' detected corners (the true model's
    coefficient count), their full covariance, and the views PnP'd again with them."""
    views = [
        ViewPoints(f"v{i}", o.P_target, o.uv)
        for i, o in enumerate(obs)
        if o is not None and o.uv is not None and o.P_target is not None
    ]
    model = {5: DistortionModel.RADTAN5, 8: DistortionModel.RADTAN8}[data.camera.dist.size]
    sol = solve_intrinsics(views, data.camera.image_size, model=model)
    if sol.covariance is None:
        raise SystemExit(f"{data.name}: the views do not determine the intrinsics' covariance")
    cam = CameraModel(sol.K, sol.distortion, data.camera.image_size)
    again: list[ViewObservation | None] = [
        None
        if o is None or o.uv is None or o.P_target is None
        else observation_from_corners(o.uv, o.P_target, cam)
        for o in obs
    ]
    return cam, sol.covariance, again


def run(
    renderer: str, seeds: int, undistorted: bool = False, calibrate: bool = False
) -> list[SummaryRow]:
    errs: dict[tuple[float, float], dict[str, list[tuple[float, float]]]] = {n: {} for n in NOISES}
    honesty = {n: Honesty() for n in NOISES}
    cells = {n: Cell() for n in NOISES}
    selected: dict[tuple[float, float], dict[str, int]] = {n: {} for n in NOISES}
    t0 = time.perf_counter()
    name = renderer
    rows: list[SummaryRow] = []
    for seed in range(seeds):
        data: CrossSet = RENDERERS[renderer](seed)
        name = data.name
        obs = data.observations(undistorted)
        camera: CameraModel = data.camera
        intrinsics: dict[str, object] = {
            # The renderers' intrinsics are the truth: an exact K has no share in X's sigma
            # (otherwise the solver derives one from the views, as on a real cell).
            "intrinsics_std": [0.0] * (4 + data.camera.dist.size)
        }
        if calibrate:
            camera, cov, obs = calibrated(data, obs)
            intrinsics = {"intrinsics_covariance": cov}
        for level, (sigma_mm, sigma_deg) in enumerate(NOISES):
            rng = np.random.default_rng(9000 + 10 * seed + level)
            poses = data.report(rng, sigma_mm, sigma_deg)
            res = solve_hand_eye(
                Setup.EYE_IN_HAND,
                list(poses),
                obs,
                camera=camera,
                **intrinsics,  # type: ignore[arg-type]
            )
            noise = (sigma_mm, sigma_deg)
            collect(errs[noise], res, data.X, np.random.default_rng(seed))
            honesty[noise].add(res, data.X, np.random.default_rng(77 + seed))
            cells[noise].add(res, errs[noise])
            sel = selected[noise]
            sel[res.selected.method] = sel.get(res.selected.method, 0) + 1
    where = "undistorted patches" if undistorted else "the distorted image"
    k = "calibrated from the same images, stored covariance" if calibrate else "exact"
    print(
        f"\n== {name}: {seeds} seeds in {time.perf_counter() - t0:.0f} s (default options; "
        f"corners refined in {where}; intrinsics {k})"
    )
    for noise in NOISES:
        title = f"{name}, robot noise {noise[0]} mm / {noise[1]} deg, {seeds} seeds"
        print_table(title, errs[noise])
        honesty[noise].print(errs[noise])
        picks = ", ".join(f"{k} {v}" for k, v in sorted(selected[noise].items()))
        print(f"  selected: {picks}")
        full, se = cells[noise].summary(np.random.default_rng(0))
        wins = cells[noise].wins()
        print(
            f"  targets: calwatch/best translation {full[0]:.2f} +- {se[0]:.2f}, rotation "
            f"{full[1]:.2f} +- {se[1]:.2f}; calwatch/bound translation {full[2]:.2f} +- "
            f"{se[2]:.2f}, rotation {full[3]:.2f} +- {se[3]:.2f} (bootstrap s.e.); calwatch "
            f"beat the best method on {wins[0]} / {wins[1]} of {wins[2]} seeds (t / r)"
        )
        rows.append((f"{name} {noise[0]} mm/{noise[1]} deg", full, se, honesty[noise], wins))
    return rows


def print_summary(rows: list[SummaryRow]) -> None:
    """One line per renderer x noise level: the target ratios (with bootstrap s.e.; calwatch/bound
    is also median(error)/median(predicted)), median |error|/predicted median per seed (honest
    1.00), the fraction of seeds inside the 95 % ellipsoid, the mean Mahalanobis^2 (honest 6) and
    the seeds calwatch beat the best method on."""
    print(
        f"\n{'cell':<34} {'cw/best t':>11} {'cw/best r':>11} {'cw/bound t':>11} "
        f"{'cw/bound r':>11} {'|e|/pred t':>10} {'|e|/pred r':>10} {'in 95%':>6} {'M2':>5} "
        f"{'wins t/r':>9}"
    )
    for name, full, se, hon, wins in rows:
        t = float(np.median(hon.z_trans)) if hon.z_trans else float("nan")
        r = float(np.median(hon.z_rot)) if hon.z_rot else float("nan")
        inside = np.mean(np.array(hon.maha2) <= CHI2_6_95) if hon.maha2 else float("nan")
        m2 = float(np.mean(hon.maha2)) if hon.maha2 else float("nan")
        print(
            f"{name:<34} {full[0]:5.2f}+-{se[0]:4.2f} {full[1]:5.2f}+-{se[1]:4.2f} "
            f"{full[2]:5.2f}+-{se[2]:4.2f} {full[3]:5.2f}+-{se[3]:4.2f} {t:10.2f} {r:10.2f} "
            f"{inside:6.0%} {m2:5.2f} {wins[0]:>3}/{wins[1]:<3}"
        )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=40)
    parser.add_argument("--renderers", default=",".join(RENDERERS))
    parser.add_argument(
        "--corner-space",
        choices=["image", "undistorted"],
        default="image",
        help="where corners are refined (the CLI's --corner-space; default image, as the CLI)",
    )
    parser.add_argument(
        "--intrinsics",
        choices=["exact", "calibrated"],
        default="exact",
        help="the renderer's true intrinsics (exact, no share in sigma), or calibrated by "
        "calwatch from the same images with their stored covariance",
    )
    args = parser.parse_args()
    rows = []
    for renderer in args.renderers.split(","):
        rows += run(
            renderer,
            args.seeds,
            args.corner_space == "undistorted",
            args.intrinsics == "calibrated",
        )
    print_summary(rows)


if __name__ == "__main__":
    main()
