"""``calwatch calibrate intrinsics|hand-eye``: solve from files, report, optionally register."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click
import numpy as np

from cli.context import CliContext
from cli.exit_codes import EXIT_CODES_HELP
from cli.hand_eye_cmd import hand_eye
from cli.render import json_option, table
from cli.solved import (
    cache_report,
    check_report_path,
    detection_cache,
    finish,
    register_solved,
    report_gates,
    solve_options,
    start_report,
)
from registry.calibrate.intrinsics import IntrinsicsRun, intrinsics_artefact, run_intrinsics
from registry.core.detect import CornerRefinement
from registry.core.distortion import DistortionModel
from registry.core.targets import parse_target_spec
from registry.io.images import list_images
from registry.registration import check_force_reason
from registry.report.intrinsics import add_intrinsics_section

__all__ = ["calibrate"]


@click.group()
def calibrate() -> None:
    """Solve a calibration from images (and robot poses) with measured residuals."""


calibrate.add_command(hand_eye)


def _progress(total: int, label: str, quiet: bool) -> Any:
    return click.progressbar(
        length=total,
        label=label,
        file=sys.stderr,
        hidden=quiet,
        show_pos=True,
    )


def _intrinsics_json(run: IntrinsicsRun) -> dict[str, Any]:
    sol = run.solution
    return {
        "K": sol.K.tolist(),
        "distortion_model": sol.model.value,
        "distortion": sol.distortion.tolist(),
        "image_size": list(sol.image_size),
        "K_std_px": {k: float(v) for k, v in zip(("fx", "fy", "cx", "cy"), sol.K_std, strict=True)},
        "covariance": None if sol.covariance is None else sol.covariance.tolist(),
        "residuals": {
            "rms_px": sol.rms_px,
            "per_view_px": sol.per_view_rms_px,
            "views_used": list(sol.views_used),
            "coverage": sol.coverage,
            "quality": sol.quality.value,
        },
        "rejected_views": [{"name": r.name, "reason": r.reason} for r in sol.views_rejected],
        "without_rejection": None
        if sol.without_rejection is None
        else {"rms_px": sol.without_rejection.rms_px, "K": sol.without_rejection.K.tolist()},
        "diagnostics": list(run.diagnostics),
        "dataset_hash": run.dataset_hash,
    }


def _intrinsics_text(run: IntrinsicsRun) -> str:
    sol = run.solution
    K, s = sol.K, sol.K_std
    lines = [
        f"intrinsics from {len(sol.views_used)} views ({len(sol.views_rejected)} rejected), "
        f"{sol.image_size[0]}x{sol.image_size[1]} px, model {sol.model.value}",
        f"  fx {K[0, 0]:.3f} ± {s[0]:.3f}  fy {K[1, 1]:.3f} ± {s[1]:.3f}  "
        f"cx {K[0, 2]:.3f} ± {s[2]:.3f}  cy {K[1, 2]:.3f} ± {s[3]:.3f} px",
        "  distortion " + " ".join(f"{d:.6g}" for d in sol.distortion),
        f"  RMS reprojection {sol.rms_px:.4f} px ({sol.quality.value}), "
        f"coverage {sol.coverage:.0%}",
    ]
    if sol.covariance is not None and len(sol.covariance) > 4:
        C = sol.covariance
        sd = np.sqrt(np.maximum(np.diag(C), 1e-300))
        rho = C / np.outer(sd, sd)
        lines.append(
            f"  correlations (full covariance stored): fx-fy {rho[0, 1]:+.2f}, "
            f"fx-k1 {rho[0, 4]:+.2f}, fy-k1 {rho[1, 4]:+.2f}"
        )
    if sol.without_rejection is not None:
        lines.append(f"  without rejection: RMS {sol.without_rejection.rms_px:.4f} px")
    if run.diagnostics:
        lines.append(
            table(
                ["severity", "code", "message"],
                [[d["severity"], d["code"], d["message"]] for d in run.diagnostics],
            )
        )
    return "\n".join(lines)


@calibrate.command("intrinsics", epilog=EXIT_CODES_HELP)
@click.option("--camera", required=True, help="Camera serial.")
@click.option("--lens", required=True, help="Lens and its fixed settings.")
@click.option(
    "--target",
    "target_text",
    required=True,
    help="Target spec, e.g. chessboard:9x6:0.025 or charuco:5x7:0.04:0.02:DICT_6X6_250.",
)
@click.option("--images", required=True, help="Folder of images, or a glob in quotes.")
@click.option(
    "--model",
    type=click.Choice([m.value for m in DistortionModel]),
    default="radtan5",
    show_default=True,
)
@click.option(
    "--fix-aspect-ratio", is_flag=True, help="Solve with fx = fy (CALIB_FIX_ASPECT_RATIO)."
)
@click.option("--keep-outliers", is_flag=True, help="Do not reject outlier views.")
@solve_options
@json_option
@click.pass_obj
def intrinsics(
    obj: CliContext,
    /,
    camera: str,
    lens: str,
    target_text: str,
    images: str,
    model: str,
    fix_aspect_ratio: bool,
    keep_outliers: bool,
    corner_refinement: str,
    workers: int | None,
    no_detection_cache: bool,
    do_register: bool,
    no_activate: bool,
    force: bool,
    reason: str | None,
    report_path: Path | None,
    as_json: bool,
) -> None:
    """Calibrate camera intrinsics from images of a target."""
    check_force_reason(force, reason)
    spec = parse_target_spec(target_text)
    check_report_path(report_path)
    files = list_images(images)
    cache = detection_cache(obj, no_detection_cache)
    with _progress(len(files), "detecting", as_json) as bar:
        run = run_intrinsics(
            files,
            spec,
            model=DistortionModel(model),
            fix_aspect_ratio=fix_aspect_ratio,
            reject_outliers=not keep_outliers,
            refinement=CornerRefinement(corner_refinement),
            workers=workers,
            on_progress=bar.update,
            cache=cache,
        )
    out = _intrinsics_json(run)
    cache_report(cache, out, as_json)
    refused = None
    if do_register:
        registered, refused = register_solved(
            obj,
            intrinsics_artefact(run, camera, lens),
            run.diagnostics,
            reason=reason,
            default_reason=f"calibrated from {len(files)} images",
            no_activate=no_activate,
            force=force,
            dataset_hash=run.dataset_hash,
        )
        if registered is not None:
            out["registered"] = registered
    if report_path is not None:  # after registering: the report names the version
        report = start_report(
            f"calwatch intrinsics: camera {camera}, lens {lens}",
            out,
            camera=camera,
            lens=lens,
            target=spec.to_string(),
            dataset_hash=run.dataset_hash,
        )
        add_intrinsics_section(report, run.solution, report_gates(obj))
        out["report"] = str(report.write(report_path))

    finish(
        out,
        as_json,
        lambda: _intrinsics_text(run),
        kind="intrinsics",
        refused=refused,
        diagnostics=run.diagnostics,
        force=force,
    )
