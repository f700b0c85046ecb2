"""The hand-eye section of a calibration report: X, every method, per-view consistency, the
target seen from the base frame, and the rotation diversity of the poses."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from registry.calibrate.hand_eye import HandEyeRun
from registry.core.handeye import Setup
from registry.gates import GateThresholds
from registry.report.html import HtmlReport
from registry.report.verdict import hand_eye_verdict

__all__ = [
    "HOLDOUT_HEADER",
    "METHOD_HEADER",
    "NOISE_HEADER",
    "add_hand_eye_section",
    "holdout_rows",
    "method_rows",
    "noise_rows",
    "sigma_split",
]

METHOD_HEADER = ["method", "mean mm", "mean deg", "RMS px", "failure"]
NOISE_HEADER = ["noise", "stated", "estimated", "used", "redundancy / rows", "note"]
HOLDOUT_HEADER = ["candidate", "held-out RMS px", "consistency mm", "consistency deg", "note"]


def noise_rows(run: HandEyeRun) -> list[list[str]]:
    """Corner and robot noise: stated (the prior), estimated from the data, used by X's sigma."""
    ref = run.result.refinement
    if ref is None:
        return []
    rows = []
    for c in ref.noise:
        note = "pinned" if c.pinned else "" if c.separable else "not separable: widened"
        rows.append(
            [
                f"{c.name.replace('_', ' ')} [{c.unit}]",
                f"{c.stated:.4g}",
                f"{c.estimated:.4g}",
                f"{c.used:.4g}",
                f"{c.redundancy:.1f} / {c.rows}",
                note,
            ]
        )
    return rows


def holdout_rows(run: HandEyeRun) -> list[list[str]]:
    """Leave-one-view-out figures of every candidate X, the selected one marked."""
    r = run.result
    best = r.best_method_holdout
    rows = []
    for h in r.holdout:
        note = "selected" if h.name == r.selected.method else ""
        if best is not None and h.name == best.name:
            note = ", ".join(n for n in (note, "best method") if n)
        rows.append(
            [h.name, f"{h.rms_px:.3f}", f"{h.consistency_mm:.3f}", f"{h.consistency_deg:.4f}", note]
        )
    return rows


def sigma_split(run: HandEyeRun) -> str | None:
    """X's 1-sigma (largest axis): the total, the bound without the intrinsics (robot and
    corner noise alone) and the intrinsics' share, and where the intrinsics' covariance came
    from (stored with them, or derived from the views)."""
    ref = run.result.refinement
    if ref is None or run.result.selected.method != "refined":
        return None
    return (
        f"total {max(ref.x_sigma_mm):.3f} mm / {max(ref.x_sigma_deg):.4f} deg; bound without "
        f"intrinsics (robot + corner noise) {max(ref.x_sigma_data_mm):.3f} mm / "
        f"{max(ref.x_sigma_data_deg):.4f} deg; intrinsics share "
        f"{max(ref.x_sigma_intrinsics_mm):.3f} mm / {max(ref.x_sigma_intrinsics_deg):.4f} deg "
        f"(added per axis in variance; intrinsics covariance {ref.intrinsics_source}: "
        f"{ref.intrinsics_covariance})"
    )


def method_rows(run: HandEyeRun) -> list[list[str]]:
    """One row per solver: consistency (mm, deg) and reprojection RMS, or why it failed."""
    rows = []
    for m in run.result.methods:
        if m.residuals is None:
            rows.append([m.method, "failed", "", "", m.failure or ""])
            continue
        r = m.residuals
        px = "-" if r.reprojection_rms_px is None else f"{r.reprojection_rms_px:.3f}"
        rows.append(
            [m.method, f"{r.consistency_mean_mm:.3f}", f"{r.consistency_mean_deg:.4f}", px, ""]
        )
    return rows


def _methods_figure(run: HandEyeRun) -> Figure:
    ok = [(m.method, m.residuals) for m in run.result.methods if m.residuals is not None]
    fig = Figure(figsize=(8, 3), layout="constrained")
    ax = fig.add_subplot()
    x = np.arange(len(ok))
    ax.bar(x - 0.2, [r.consistency_mean_mm for _, r in ok], 0.4, label="mean mm")
    ax.bar(x + 0.2, [r.consistency_mean_deg * 10 for _, r in ok], 0.4, label="mean deg x10")
    ax.set_xticks(x, [name for name, _ in ok], rotation=30, ha="right")
    ax.set_ylabel("fixed-target consistency")
    ax.set_yscale("log")
    ax.legend()
    return fig


def _per_view_figure(run: HandEyeRun) -> Figure:
    res = run.result.residuals
    fig = Figure(figsize=(8, 3), layout="constrained")
    ax = fig.add_subplot()
    idx = list(run.result.views_used)
    ax.bar(range(len(idx)), res.per_view_mm, color="#47a")
    ax.set_xticks(range(len(idx)), [str(i) for i in idx])
    ax.set_xlabel("view (pose index)")
    ax.set_ylabel("consistency [mm]")
    return fig


def _target_in_base(run: HandEyeRun) -> np.ndarray:
    """Target origins in the base frame as observed through X, one per view used, metres."""
    r = run.result
    X = r.transform.matrix
    out = []
    for i in r.views_used:
        obs = run.observations[i]
        if obs is None:
            continue
        if r.setup is Setup.EYE_IN_HAND:
            T = run.inputs.poses[i] @ X @ obs.T_cam_target
        else:
            T = X @ obs.T_cam_target
        out.append(T[:3, 3])
    return np.asarray(out)


def _positions_figure(run: HandEyeRun) -> Figure:
    P = _target_in_base(run) * 1000
    flange = np.asarray([run.inputs.poses[i][:3, 3] for i in run.result.views_used]) * 1000
    fig = Figure(figsize=(8, 4), layout="constrained")
    for k, (a, b, name) in enumerate(((0, 1, "x-y"), (0, 2, "x-z"))):
        ax = fig.add_subplot(1, 2, k + 1)
        ax.scatter(flange[:, a], flange[:, b], s=12, marker="x", label="flange")
        ax.scatter(P[:, a], P[:, b], s=12, label="target (through X)")
        ax.set_title(f"base frame {name} [mm]")
        ax.set_xlabel(f"{name[0]} [mm]")
        ax.set_ylabel(f"{name[2]} [mm]")
        ax.set_aspect("equal", adjustable="datalim")
        if k == 0:
            ax.legend(fontsize=7)
    return fig


def _diversity_figure(run: HandEyeRun) -> Figure:
    rv = []
    poses = [run.inputs.poses[i] for i in run.result.views_used]
    for a in range(len(poses)):
        for b in range(a + 1, len(poses)):
            R = poses[a][:3, :3].T @ poses[b][:3, :3]
            angle = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))
            if angle > 1e-6:
                axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
                rv.append(axis / np.linalg.norm(axis) * np.degrees(angle))
    V = np.asarray(rv).reshape(-1, 3)
    fig = Figure(figsize=(8, 4), layout="constrained")
    fig.suptitle("relative rotations between poses: axis x angle [deg]")
    for k, (a, b, name) in enumerate(((0, 1, "x-y"), (0, 2, "x-z"))):
        ax = fig.add_subplot(1, 2, k + 1)
        ax.scatter(V[:, a], V[:, b], s=6)
        ax.set_title(f"projected on {name}")
        ax.set_xlabel(f"{name[0]} [deg]")
        ax.set_ylabel(f"{name[2]} [deg]")
        ax.set_aspect("equal", adjustable="datalim")
    return fig


def add_hand_eye_section(report: HtmlReport, run: HandEyeRun, limits: GateThresholds) -> None:
    """Append X, the verdict under the registry's acceptance ``limits``, the method comparison,
    residuals and diagnostics of ``run`` to ``report``."""
    r = run.result
    res = r.residuals
    report.heading(f"Hand-eye ({r.setup.value}): {r.transform.name}")
    verdict = hand_eye_verdict(
        res.consistency_mean_mm,
        res.consistency_mean_deg,
        limits,
        error_codes=tuple(d.code.value for d in r.errors),
    )
    report.paragraph(verdict.text, css=verdict.css)
    report.table(
        ["row", "c0", "c1", "c2", "c3"],
        [[f"r{i}", *(f"{v:.6f}" for v in row)] for i, row in enumerate(r.transform.matrix)],
    )
    report.paragraph(f"Selected: {r.selected.method} — {r.selected.reason}")
    if (uncertainty := r.x_uncertainty()) is not None:
        report.paragraph(
            "Predicted 1σ of X along the camera's x, y, z axes (bundle adjustment covariance "
            "with the noise estimated from the data, plus the intrinsics' share): " + uncertainty
        )
    if (split := sigma_split(run)) is not None:
        report.paragraph("Largest-axis 1σ of X " + split)
    if noise_rows(run):
        report.table(NOISE_HEADER, noise_rows(run))
    if r.holdout:
        report.table(HOLDOUT_HEADER, holdout_rows(run))
    rpx = "-" if res.reprojection_rms_px is None else f"{res.reprojection_rms_px:.3f}"
    report.table(
        ["residual", "value"],
        [
            [
                "consistency mean / max [mm]",
                f"{res.consistency_mean_mm:.3f} / {res.consistency_max_mm:.3f}",
            ],
            [
                "consistency mean / max [deg]",
                f"{res.consistency_mean_deg:.4f} / {res.consistency_max_deg:.4f}",
            ],
            [
                "camera→target vs PnP [mm, deg]",
                f"{res.cam_target_vs_pnp_mean_mm:.3f}, {res.cam_target_vs_pnp_mean_deg:.4f}",
            ],
            ["reprojection RMS [px]", rpx],
            [
                "method spread [mm, deg]",
                f"{r.method_spread.max_mm:.3f}, {r.method_spread.max_deg:.4f}",
            ],
            [
                "rotation diversity (λ2/λ1, range)",
                f"{r.diversity.ratio:.3f}, {r.diversity.range_deg:.1f} deg",
            ],
            ["poses used / given", f"{len(r.views_used)} / {len(run.inputs.poses)}"],
        ],
    )
    report.table(METHOD_HEADER, method_rows(run))
    if r.rejected_samples:
        report.table(["rejected pose", "reason"], [[s.index, s.reason] for s in r.rejected_samples])
    if r.diagnostics:
        report.table(
            ["severity", "code", "message"],
            [[d.severity.value, d.code.value, d.message] for d in r.diagnostics],
        )
    report.figure(_methods_figure(run), "Fixed-target consistency of every method (log scale)")
    report.figure(_per_view_figure(run), "Consistency per view of the selected X")
    report.figure(_positions_figure(run), "Flange and target positions in the base frame")
    report.figure(_diversity_figure(run), "Rotation diversity of the robot poses")
