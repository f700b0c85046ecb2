"""The intrinsics section of a calibration report: numbers, per-view errors, residual field."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from registry.core.intrinsics import IntrinsicsSolution
from registry.gates import GateThresholds
from registry.report.html import HtmlReport
from registry.report.verdict import intrinsics_verdict

__all__ = ["add_intrinsics_section"]


def _per_view_figure(sol: IntrinsicsSolution) -> Figure:
    fig = Figure(figsize=(8, 3), layout="constrained")
    ax = fig.add_subplot()
    names = list(sol.per_view_rms_px)
    ax.bar(range(len(names)), [sol.per_view_rms_px[n] for n in names], color="#4a7")
    ax.axhline(sol.rms_px, color="k", lw=1, ls="--", label=f"overall {sol.rms_px:.3f} px")
    ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("RMS reprojection error [px]")
    ax.legend()
    return fig


def _residual_field_figure(sol: IntrinsicsSolution) -> Figure:
    w, h = sol.image_size
    fig = Figure(figsize=(8, 8 * h / w), layout="constrained")
    ax = fig.add_subplot()
    uv = np.concatenate([sol.image_points[n] for n in sol.views_used])
    r = np.concatenate([sol.residuals_px[n] for n in sol.views_used])
    mag = np.linalg.norm(r, axis=1)
    # Arrows exaggerated so that a 0.2 px residual is visible on a full-frame plot.
    scale = 0.04 * w / max(float(np.percentile(mag, 95)), 1e-9)
    q = ax.quiver(
        uv[:, 0],
        uv[:, 1],
        r[:, 0] * scale,
        r[:, 1] * scale,
        mag,
        angles="xy",
        scale_units="xy",
        scale=1,
        cmap="viridis",
        width=0.002,
    )
    fig.colorbar(q, ax=ax, label="|residual| [px]")
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.set_aspect("equal")
    ax.set_title(f"residuals over the image (arrows x{scale:.0f})")
    return fig


def add_intrinsics_section(
    report: HtmlReport, sol: IntrinsicsSolution, limits: GateThresholds
) -> None:
    """Append the numbers, the verdict under the registry's acceptance ``limits`` and the plots
    of ``sol`` to ``report``."""
    report.heading("Intrinsics")
    verdict = intrinsics_verdict(sol.rms_px, limits)
    report.paragraph(verdict.text, css=verdict.css)
    fx, fy, cx, cy = sol.K[0, 0], sol.K[1, 1], sol.K[0, 2], sol.K[1, 2]
    sx, sy, scx, scy = sol.K_std
    report.table(
        ["quantity", "value", "1σ"],
        [
            ["fx [px]", f"{fx:.3f}", f"{sx:.3f}"],
            ["fy [px]", f"{fy:.3f}", f"{sy:.3f}"],
            ["cx [px]", f"{cx:.3f}", f"{scx:.3f}"],
            ["cy [px]", f"{cy:.3f}", f"{scy:.3f}"],
            ["distortion " + sol.model.value, ", ".join(f"{d:.6g}" for d in sol.distortion), ""],
            ["image size [px]", f"{sol.image_size[0]} x {sol.image_size[1]}", ""],
            ["RMS reprojection [px]", f"{sol.rms_px:.4f}", ""],
            ["views used / rejected", f"{len(sol.views_used)} / {len(sol.views_rejected)}", ""],
            ["image coverage", f"{sol.coverage:.0%}", ""],
        ],
    )
    if sol.views_rejected:
        report.table(["rejected view", "reason"], [[v.name, v.reason] for v in sol.views_rejected])
    if sol.without_rejection is not None:
        wr = sol.without_rejection
        report.paragraph(
            f"Without rejection: RMS {wr.rms_px:.4f} px, fx {wr.K[0, 0]:.3f}, fy {wr.K[1, 1]:.3f}, "
            f"cx {wr.K[0, 2]:.3f}, cy {wr.K[1, 2]:.3f}."
        )
    for w in sol.warnings:
        report.paragraph(f"Warning: {w}", css="verdict-acceptable")
    report.figure(_per_view_figure(sol), "Per-view RMS reprojection error")
    report.figure(_residual_field_figure(sol), "Reprojection residuals over the image")
