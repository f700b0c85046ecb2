"""``calwatch budget``: the error budget of a camera's active calibration chain."""

from __future__ import annotations

import click

from cli.context import CliContext
from cli.registry_opts import open_registry
from cli.render import emit, json_option, table
from registry.artefacts import (
    ArtefactKind,
    HandEyeResiduals,
    IntrinsicsPayload,
    IntrinsicsResiduals,
    StreamKey,
)
from registry.core.budget import error_budget
from registry.errors import InvalidInput

__all__ = ["budget"]


@click.command()
@click.option("--camera", required=True, help="Camera serial.")
@click.option("--lens", required=True, help="Lens.")
@click.option("--distance-m", type=float, required=True, help="Working distance, metres.")
@click.option(
    "--robot-repeatability-mm",
    type=float,
    default=0.0,
    show_default=True,
    help="ISO 9283 pose repeatability RP of the robot, mm.",
)
@click.option(
    "--pose-error-mm",
    type=float,
    default=0.0,
    show_default=True,
    help="1-sigma error of the part pose estimation, mm.",
)
@json_option
@click.pass_obj
def budget(
    obj: CliContext,
    /,
    camera: str,
    lens: str,
    distance_m: float,
    robot_repeatability_mm: float,
    pose_error_mm: float,
    as_json: bool,
) -> None:
    """Combine the registered residuals into a quoted tolerance at the working distance."""
    with open_registry(obj) as reg:
        intr = reg.active(StreamKey(kind=ArtefactKind.INTRINSICS, camera=camera, lens=lens))
        he = reg.active(StreamKey(kind=ArtefactKind.HAND_EYE, camera=camera, lens=lens))
    if intr is None or he is None:
        missing = "intrinsics" if intr is None else "hand-eye"
        raise InvalidInput(f"no active {missing} for camera {camera} lens {lens}")
    for v in (intr, he):
        if v.artefact.unmeasured is not None:
            raise InvalidInput(
                f"{v.key} version {v.version} is {v.artefact.unmeasured.describe()}: it has no "
                "residuals to budget; measure it (calibrate) first"
            )
    ip, ir, hr = intr.artefact.payload, intr.artefact.residuals, he.artefact.residuals
    assert isinstance(ip, IntrinsicsPayload) and isinstance(ir, IntrinsicsResiduals)
    assert isinstance(hr, HandEyeResiduals)
    b = error_budget(
        distance_m=distance_m,
        focal_px=float(ip.K[0][0] + ip.K[1][1]) / 2,
        reprojection_rms_px=ir.rms_px,
        hand_eye_rotation_deg=hr.consistency_mean_deg,
        hand_eye_translation_mm=hr.consistency_mean_mm,
        robot_repeatability_mm=robot_repeatability_mm,
        pose_error_mm=pose_error_mm,
    )
    data = {
        "camera": camera,
        "lens": lens,
        "distance_m": distance_m,
        "intrinsics_version": intr.version,
        "hand_eye_version": he.version,
        "terms": [{"name": t.name, "sigma_mm": t.sigma_m * 1e3, "basis": t.basis} for t in b.terms],
        "sigma_mm": b.sigma_m * 1e3,
        "tolerance_3sigma_mm": b.tolerance_m * 1e3,
        "quote": b.quote(),
    }

    def human() -> str:
        rows = [[t.name, f"{t.sigma_m * 1e3:.3f}", t.basis] for t in b.terms]
        return (
            f"error budget of camera {camera} (intrinsics v{intr.version}, hand-eye "
            f"v{he.version}):\n" + table(["term", "1σ mm", "from"], rows) + f"\n{b.quote()}"
        )

    emit(data, as_json, human)
