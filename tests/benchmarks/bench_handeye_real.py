"""Hand-eye on a real set: leave-one-view-out prediction of every candidate X.

    python -m tests.benchmarks.bench_handeye_real
    python -m tests.benchmarks.bench_handeye_real --eye-in-hand DIR [--views 2,3,4]

ROS-Industrial's eye-to-hand ChArUco set (ABB arm, 16 views, 14 usable;
../shared/data/industrial_calibration_test_set_charuco): with the default options (robot noise
estimated from the data) and with the default noise pinned (the solver before the estimate),
the held-out reprojection RMS (px) and target consistency (mm, deg) of the refined X and every
OpenCV method, which X is selected and why, the noise found, X's sigma split (robot + corners
vs intrinsics), the published acceptance figures, and the time of the solve next to a baseline
measured in the same run (the seven methods alone). Then the intrinsics' share as a real cell
has it: intrinsics calibrated by calwatch (``solve_intrinsics``, radtan5) from the corners of the
same usable views, the views PnP'd with them, and X solved twice, with the calibration's stored
full covariance and without it (the share derived from the views, as for intrinsics registered
without one).

``--eye-in-hand DIR``: the same table for Jin et al.'s real eye-in-hand ChArUco set instead (a
checkout's ``eyeinhand_rs_pattern`` folder, see :mod:`tests.benchmarks.jin_eih_data` and
docs/accuracy.md; not in this repository), its views ``--views`` (capture numbers) or all; with
the dataset's intrinsics, then with calwatch's from the same views.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel
from registry.core.handeye import HandEyeResult, Setup, observation_from_corners, solve_hand_eye
from registry.core.handeye.methods import run_methods
from registry.core.handeye.model import ViewObservation, as_pinhole, robot_side
from registry.core.handeye.projection import pack_corners
from registry.core.intrinsics import ViewPoints, solve_intrinsics
from tests.benchmarks import jin_eih_data
from tests.registry.core.handeye.rosi_data import load

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
DATASET = "industrial_calibration_test_set_charuco"
WEAK = (2, 15)
IMAGE_SIZE = (1600, 1200)


def report(label: str, res: HandEyeResult, cpu: float, base: float, dataset: str = DATASET) -> None:
    r = res.residuals
    assert r.reprojection_rms_px is not None
    print(f"\n{dataset}, {label}: {len(res.views_used)} views; solve {cpu:.1f} s CPU")
    print(f"  ({cpu / base:.0f}x the 7 methods with their residuals alone, {base:.2f} s)")
    print(f"  selected {res.selected.method}: {res.selected.reason}")
    print(
        f"  acceptance: reprojection RMS / 2 {r.reprojection_rms_px / 2:.3f} px (< 1.5), "
        f"camera->target vs PnP {r.cam_target_vs_pnp_mean_mm:.2f} mm (< 6) / "
        f"{r.cam_target_vs_pnp_mean_deg:.3f} deg (< 1.5)"
    )
    print(f"  {'candidate':<12} {'held-out px':>11} {'mm':>8} {'deg':>8}")
    for h in res.holdout:
        mark = " <- selected" if h.name == res.selected.method else ""
        print(
            f"  {h.name:<12} {h.rms_px:11.3f} {h.consistency_mm:8.3f} "
            f"{h.consistency_deg:8.4f}{mark}"
        )
    best, sel = res.best_method_holdout, res.holdout_of(res.selected.method)
    if best is not None and sel is not None:
        ratio = sel.rms_px / best.rms_px
        print(f"  selected / best method ({best.name}), held-out px: {ratio:.3f}")
    ref = res.refinement
    if ref is not None:
        for n in ref.noise:
            print(
                f"  noise {n.name:<18} stated {n.stated:8.4g} estimated {n.estimated:8.4g} "
                f"used {n.used:8.4g} {n.unit} (redundancy {n.redundancy:.1f} of {n.rows})"
            )
        print(
            f"  1-sigma of X, largest axis: total {max(ref.x_sigma_mm):.3f} mm / "
            f"{max(ref.x_sigma_deg):.4f} deg; robot + corners {max(ref.x_sigma_data_mm):.3f} "
            f"mm / {max(ref.x_sigma_data_deg):.4f} deg; intrinsics "
            f"{max(ref.x_sigma_intrinsics_mm):.3f} mm / {max(ref.x_sigma_intrinsics_deg):.4f} "
            f"deg ({ref.intrinsics_covariance})"
        )
    for d in res.diagnostics:
        print(f"  [{d.severity.value}] {d.code.value}: {d.message}")


def main_abb() -> None:
    root = DATA / DATASET
    if not (root / "cal_data.yaml").is_file():
        raise SystemExit(f"{root} not found")
    ro = load(root)
    keep = [i for i, o in enumerate(ro.observations) if o is not None and i not in WEAK]
    A = robot_side(Setup.EYE_TO_HAND, np.array(ro.T_base_tool0)[keep])
    used = [o for i, o in enumerate(ro.observations) if i in keep and o is not None]
    B = np.array([o.T_cam_target for o in used])
    t0 = time.process_time()
    run_methods(A, B, ro.camera, pack_corners(used))
    base = time.process_time() - t0
    for label, pin in (("default options", False), ("default noise pinned", True)):
        t0 = time.process_time()
        res = solve_hand_eye(
            Setup.EYE_TO_HAND,
            ro.T_base_tool0,
            ro.observations,
            camera=ro.camera,
            pin_robot_noise=pin,
        )
        report(label, res, time.process_time() - t0, base)
    views = [
        ViewPoints(f"v{i}", o.P_target, o.uv)
        for i, o in enumerate(ro.observations)
        if i in keep and o is not None and o.uv is not None and o.P_target is not None
    ]
    sol = solve_intrinsics(views, IMAGE_SIZE)
    print(
        f"\ncalwatch intrinsics from the {len(views)} usable views: fx {sol.K[0, 0]:.2f} "
        f"fy {sol.K[1, 1]:.2f} cx {sol.K[0, 2]:.2f} cy {sol.K[1, 2]:.2f} px, RMS "
        f"{sol.rms_px:.3f} px (the dataset's: fx {ro.camera.K[0, 0]:.2f} fy "
        f"{ro.camera.K[1, 1]:.2f} cx {ro.camera.K[0, 2]:.2f} cy {ro.camera.K[1, 2]:.2f})"
    )
    cam = CameraModel(sol.K, sol.distortion, IMAGE_SIZE)
    obs = [
        None
        if o is None or o.uv is None or o.P_target is None
        else observation_from_corners(o.uv, o.P_target, cam)
        for o in ro.observations
    ]
    for label, cov in (
        ("calwatch intrinsics, stored covariance", sol.covariance),
        ("calwatch intrinsics, no covariance (derived)", None),
    ):
        t0 = time.process_time()
        res = solve_hand_eye(
            Setup.EYE_TO_HAND, ro.T_base_tool0, obs, camera=cam, intrinsics_covariance=cov
        )
        report(label, res, time.process_time() - t0, base)


def solve_and_report(
    label: str,
    poses: Sequence[NDArray[np.float64]],
    obs: Sequence[ViewObservation | None],
    cam: CameraModel,
    base: float,
    dataset: str,
    *,
    pin_robot_noise: bool = False,
    intrinsics_covariance: NDArray[np.float64] | None = None,
) -> None:
    t0 = time.process_time()
    res = solve_hand_eye(
        Setup.EYE_IN_HAND,
        poses,
        obs,
        camera=cam,
        pin_robot_noise=pin_robot_noise,
        intrinsics_covariance=intrinsics_covariance,
    )
    report(label, res, time.process_time() - t0, base, dataset)
    X = res.transform.matrix
    print(f"  X = T_flange_cam: t {np.round(X[:3, 3] * 1000, 2).tolist()} mm")


def main_eye_in_hand(root: Path, captures: Sequence[int] | None) -> None:
    js = jin_eih_data.load(root, captures)
    name = f"{root.name} (eye-in-hand, captures {','.join(map(str, js.captures))})"
    K = js.camera.K
    print(
        f"dataset intrinsics fitted from the depth corners: fx {K[0, 0]:.2f} fy {K[1, 1]:.2f} "
        f"cx {K[0, 2]:.2f} cy {K[1, 2]:.2f} px, no distortion (fit RMS {js.fit_rms_px:.2g} px)"
    )
    obs = [observation_from_corners(uv, js.board, js.camera) for uv in js.uv]
    pinhole, views = as_pinhole(js.camera, obs)
    used = [o for o in views if o is not None]
    A = robot_side(Setup.EYE_IN_HAND, np.array(js.T_base_tool))
    B = np.array([o.T_cam_target for o in used])
    t0 = time.process_time()
    run_methods(A, B, pinhole, pack_corners(used))
    base = time.process_time() - t0
    for label, pin in (
        ("dataset intrinsics, default options", False),
        ("default noise pinned", True),
    ):
        solve_and_report(label, js.T_base_tool, obs, js.camera, base, name, pin_robot_noise=pin)
    sol = solve_intrinsics(
        [ViewPoints(f"c{n}", js.board, uv) for n, uv in zip(js.captures, js.uv, strict=True)],
        jin_eih_data.IMAGE_SIZE,
    )
    print(
        f"\ncalwatch intrinsics from the {len(js.uv)} views (radtan5): fx {sol.K[0, 0]:.2f} "
        f"fy {sol.K[1, 1]:.2f} cx {sol.K[0, 2]:.2f} cy {sol.K[1, 2]:.2f} px, dist "
        f"{np.round(sol.distortion, 4).tolist()}, RMS {sol.rms_px:.3f} px"
    )
    cam = CameraModel(sol.K, sol.distortion, jin_eih_data.IMAGE_SIZE)
    obs = [observation_from_corners(uv, js.board, cam) for uv in js.uv]
    label = "calwatch intrinsics, stored covariance"
    solve_and_report(
        label, js.T_base_tool, obs, cam, base, name, intrinsics_covariance=sol.covariance
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--eye-in-hand", type=Path, metavar="DIR", help="Jin et al.'s set")
    parser.add_argument("--views", help="capture numbers, comma-separated (default: all)")
    args = parser.parse_args()
    if args.eye_in_hand is None:
        if args.views:
            parser.error("--views needs --eye-in-hand")
        main_abb()
        return
    captures = None if not args.views else [int(v) for v in args.views.split(",")]
    main_eye_in_hand(args.eye_in_hand, captures)


if __name__ == "__main__":
    main()
