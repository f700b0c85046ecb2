"""``calwatch monitor reanchor|verify``: turn a drift alarm into a provisional X, and confirm it
with evidence it did not use."""

from __future__ import annotations

import math
import time
from pathlib import Path

import click
import numpy as np

from cli.context import CliContext
from cli.exit_codes import EXIT_CODES_HELP, ExitCode, VerdictError
from cli.registry_opts import open_registry
from cli.render import emit, json_option
from monitor.check.capture import open_camera
from monitor.check.reanchor import LensChanged, reanchor
from monitor.check.verify import provisional_hand_eye, verify_holdout
from monitor.config import MonitorSettings, load_section
from registry.artefacts import ArtefactKind, IntrinsicsPayload, StreamKey
from registry.calibrate.hand_eye import inputs_from_files
from registry.core.poses import PoseFormat
from registry.core.targets import parse_target_spec
from registry.io.intrinsics_file import camera_model_from_payload

__all__ = ["reanchor_command", "verify_command"]


@click.command("reanchor", epilog=EXIT_CODES_HELP)
@click.option("--camera", "serial", required=True, help="Camera serial from [monitor] cameras.")
@click.option("--frames", type=click.IntRange(2, 100), default=10, show_default=True)
@click.option("--reason", default=None, help="Why (recorded; default names the check).")
@json_option
@click.pass_obj
def reanchor_command(
    ctx: CliContext, serial: str, frames: int, reason: str | None, as_json: bool
) -> None:
    """After a confirmed drift (the last check warn or alarm), register X corrected from the
    fiducial as a provisional hand-eye version. Refused (exit 11, nothing registered) when the
    fiducial says the lens changed; exit 1 without a confirmed drift."""
    cfg = load_section(MonitorSettings, ctx.config_path).camera(serial)
    with (
        open_registry(ctx) as registry,
        open_camera(cfg.source, time.time_ns, serial=cfg.serial, fiducial=cfg.fiducial) as cam,
    ):
        try:
            done = reanchor(cfg, cam, registry, time.time_ns(), frames=frames, reason=reason)
        except LensChanged as exc:
            raise VerdictError(ExitCode.ALARM, str(exc)) from exc
    v = done.result.version
    ra = done.reanchored
    ev = done.evidence
    moved_mm = 1000.0 * float(np.linalg.norm(done.moved.t))
    moved_deg = math.degrees(float(np.arccos(np.clip((np.trace(done.moved.R) - 1) / 2, -1, 1))))
    data = {
        "camera": serial,
        "version": v.version,
        "provisional": True,
        "lineage": v.artefact.lineage.model_dump(mode="json"),
        "X": ra.X.to_dict(),
        "x_sigma_mm": list(ra.sigma_mm),
        "x_sigma_deg": list(ra.sigma_deg),
        "moved_mm": moved_mm,
        "moved_deg": moved_deg,
        "reprojection_rms_px": ev.rms_px,
        "reference_reprojection_rms_px": ev.reference_rms_px,
        "focal_scale_change": ev.scale_change,
        "focal_scale_change_sigma": ev.scale_change_sigma,
        "notes": ev.notes,
    }

    def human() -> str:
        lin = v.artefact.lineage
        lines = [
            f"hand-eye v{v.version} for camera {serial} (PROVISIONAL, active): re-anchored "
            f"from fiducial reference v{lin.fiducial_reference_version} after check "
            f"#{lin.check_id}, correcting v{lin.previous_hand_eye_version}",
            f"  the camera moved {moved_mm:.2f} mm, {moved_deg:.3f} deg",
            "  X 1-sigma (camera axes x y z): "
            + " ".join(f"{s:.3f}" for s in ra.sigma_mm)
            + " mm, "
            + " ".join(f"{s:.4f}" for s in ra.sigma_deg)
            + " deg",
            f"  lens unchanged: reprojection {ev.rms_px:.3f} px"
            + ("" if ev.reference_rms_px is None else f" (commissioning {ev.reference_rms_px:.3f})")
            + (
                ""
                if ev.scale_change is None or ev.scale_change_sigma is None
                else f", focal scale {100 * ev.scale_change:+.2f} % "
                f"(sigma {100 * ev.scale_change_sigma:.2f} %)"
            ),
            f"  confirm it: calwatch monitor verify --camera {serial} --poses ... --images ...",
        ]
        lines += [f"note: {n}" for n in ev.notes]
        return "\n".join(lines)

    emit(data, as_json, human)


@click.command("verify", epilog=EXIT_CODES_HELP)
@click.option("--camera", "serial", required=True, help="Camera serial from [monitor] cameras.")
@click.option("--target", "target_text", default=None, help="Target spec of the hold-out views.")
@click.option("--images", default=None, help="Folder or glob of 2-4 images, one per pose.")
@click.option(
    "--poses",
    "poses_file",
    type=click.Path(exists=True, path_type=Path),
    default=None,
    help="Robot poses T_base_flange of the images, as for `calibrate hand-eye --poses`.",
)
@click.option("--pose-format", default=None, help="As for `calibrate hand-eye --pose-format`.")
@click.option("--units", type=click.Choice(["m", "mm"]), default=None)
@json_option
@click.pass_obj
def verify_command(
    ctx: CliContext,
    serial: str,
    target_text: str | None,
    images: str | None,
    poses_file: Path | None,
    pose_format: str | None,
    units: str | None,
    as_json: bool,
) -> None:
    """Confirm the provisional X with a hold-out check: the robot shows a target at 2-4 poses
    (poses and images as for `calibrate hand-eye`). Pass: a confirm event ("verified: ...");
    fail: exit 11 with what disagreed. Re-checking the fiducial it was anchored to is circular
    and refused."""
    cfg = load_section(MonitorSettings, ctx.config_path).camera(serial)
    missing = [
        n
        for n, val in (
            ("--target", target_text),
            ("--images", images),
            ("--poses", poses_file),
            ("--pose-format", pose_format),
        )
        if val is None
    ]
    if missing:
        raise click.UsageError(
            f"verify needs a hold-out check ({', '.join(missing)} missing): re-checking the "
            f"fiducial {cfg.fiducial} the X was anchored to agrees by construction (circular)"
        )
    assert target_text and images and poses_file and pose_format
    with open_registry(ctx) as registry:
        v = provisional_hand_eye(registry, cfg.serial, cfg.lens)
        intr = registry.active(
            StreamKey(kind=ArtefactKind.INTRINSICS, camera=cfg.serial, lens=cfg.lens)
        )
        assert intr is not None and isinstance(intr.artefact.payload, IntrinsicsPayload)
        payload = v.artefact.payload
        setup = payload.setup  # type: ignore[union-attr]
        inputs = inputs_from_files(
            setup,
            images,
            poses_file,
            PoseFormat.from_name(pose_format),
            units,
            parse_target_spec(target_text),
            camera_model_from_payload(intr.artefact.payload),
        )
        done = verify_holdout(registry, cfg.serial, cfg.lens, inputs)
    h = done.holdout
    data = {
        "camera": serial,
        "version": done.version.version,
        "passed": h.passed,
        "views": h.views,
        "consistency_mm": h.consistency_mm,
        "consistency_deg": h.consistency_deg,
        "reprojection_px": h.reprojection_px,
        "limits": {"mm": h.limit_mm, "deg": h.limit_deg, "px": h.limit_px},
        "held_to_hand_eye_version": done.measured_version,
        "problems": h.problems,
        "confirmed": done.event is not None,
    }

    def human() -> str:
        rp = "-" if h.reprojection_px is None else f"{h.reprojection_px:.2f}"
        lines = [
            f"hand-eye v{done.version.version} of camera {serial}: "
            + ("verified, confirmed" if h.passed else "NOT verified, still provisional"),
            f"  {h.views} hold-out views: consistency {h.consistency_mm:.2f} mm (limit "
            f"{h.limit_mm:.2f}), {h.consistency_deg:.3f} deg (limit {h.limit_deg:.3f}), "
            f"reprojection {rp} px (limit {h.limit_px:.2f}); limits from hand-eye "
            f"v{done.measured_version}",
        ]
        lines += [f"  {p}" for p in h.problems]
        return "\n".join(lines)

    emit(data, as_json, human)
    if not h.passed:
        raise VerdictError(ExitCode.ALARM, "verify failed: " + "; ".join(h.problems))
