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
from monitor.check.capture import open_configured_camera
from monitor.check.reanchor import LensChanged, reanchor
from monitor.check.second_fiducial import (
    SecondFiducial,
    check_second_fiducial,
    drift_axes_mm_deg,
    second_reference,
)
from monitor.check.verify import (
    confirm_verified,
    holdout_result,
    measured_hand_eye,
    provisional_hand_eye,
)
from monitor.config import CameraConfig, MonitorSettings, load_section
from registry.artefacts import ArtefactKind, HandEyePayload, IntrinsicsPayload, StreamKey
from registry.calibrate.hand_eye import inputs_from_files
from registry.core.holdout_check import HoldoutResult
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
        open_configured_camera(cfg) as cam,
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
            f"  confirm it: calwatch monitor verify --camera {serial}"
            + (
                ""
                if cfg.verify_fiducial is not None
                else " --target ... --poses ... --pose-format ... --images ..."
            ),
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
@click.option(
    "--frames",
    type=click.IntRange(2, 100),
    default=None,
    help="Frames of the second fiducial (default: the camera's frames_per_check).",
)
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
    frames: int | None,
    as_json: bool,
) -> None:
    """Confirm the provisional X with evidence it did not use: the camera's second fiducial
    (`verify_fiducial`, commissioned with the fiducial) measured through it, and/or a hold-out
    check (the robot shows a target at 2-4 poses; poses and images as for `calibrate
    hand-eye`); both must pass when both are there. Pass: a confirm event ("verified: ...");
    fail: exit 11 with what disagreed. Re-checking the fiducial it was anchored to is circular
    and refused."""
    cfg = load_section(MonitorSettings, ctx.config_path).camera(serial)
    holdout_opts = (
        ("--target", target_text),
        ("--images", images),
        ("--poses", poses_file),
        ("--pose-format", pose_format),
    )
    missing = [n for n, val in holdout_opts if val is None]
    if missing and len(missing) < len(holdout_opts):
        raise click.UsageError(
            f"a hold-out check needs --target, --images, --poses and --pose-format "
            f"({', '.join(missing)} missing)"
        )
    with open_registry(ctx) as registry:
        v = provisional_hand_eye(registry, cfg.serial, cfg.lens)
        ref = second_reference(registry, cfg, measured_hand_eye(registry, v).version)
        if missing and ref is None:
            raise click.UsageError(_nothing_to_verify(cfg))
        second = None
        if ref is not None:
            with open_configured_camera(cfg) as cam:
                second = check_second_fiducial(
                    cfg,
                    cam,
                    registry,
                    v,
                    ref,
                    time.time_ns(),
                    frames=frames or cfg.frames_per_check,
                )
        holdout = None
        if not missing:
            assert target_text and images and poses_file and pose_format
            intr = registry.active(
                StreamKey(kind=ArtefactKind.INTRINSICS, camera=cfg.serial, lens=cfg.lens)
            )
            assert intr is not None and isinstance(intr.artefact.payload, IntrinsicsPayload)
            payload = v.artefact.payload
            assert isinstance(payload, HandEyePayload)
            inputs = inputs_from_files(
                payload.setup,
                images,
                poses_file,
                PoseFormat.from_name(pose_format),
                units,
                parse_target_spec(target_text),
                camera_model_from_payload(intr.artefact.payload),
            )
            holdout = holdout_result(registry, v, inputs)
        done = confirm_verified(registry, v, holdout=holdout, second=second)
    data: dict[str, object] = {
        "camera": serial,
        "version": done.version.version,
        "passed": done.passed,
        "held_to_hand_eye_version": done.measured_version,
        "problems": done.problems,
        "confirmed": done.event is not None,
        "holdout": None if holdout is None else _holdout_data(holdout),
        "second_fiducial": None if second is None else _second_data(second),
    }
    if cfg.verify_fiducial is not None and ref is None:
        data["notes"] = [_uncommissioned_note(cfg)]

    def human() -> str:
        lines = [
            f"hand-eye v{done.version.version} of camera {serial}: "
            + ("verified, confirmed" if done.passed else "NOT verified, still provisional")
        ]
        if second is not None:
            lines.append(_second_human(second))
        if holdout is not None:
            lines.append(_holdout_human(holdout, done.measured_version))
        lines += [f"  {p}" for p in done.problems]
        if cfg.verify_fiducial is not None and ref is None:
            lines.append(f"note: {_uncommissioned_note(cfg)}")
        return "\n".join(lines)

    emit(data, as_json, human)
    if second is not None and not second.measured:
        raise VerdictError(ExitCode.FAILED, "verify failed: " + "; ".join(second.problems))
    if not done.passed:
        raise VerdictError(ExitCode.ALARM, "verify failed: " + "; ".join(done.problems))


def _nothing_to_verify(cfg: CameraConfig) -> str:
    second = (
        f"commission the second fiducial {cfg.verify_fiducial} (`calwatch monitor commission` "
        "through the measured calibration)"
        if cfg.verify_fiducial is not None
        else "a second fiducial (`verify_fiducial` in the camera's config, then commission)"
    )
    return (
        "verify needs evidence the re-anchor did not use: a hold-out check (--target, "
        f"--images, --poses, --pose-format) or {second}; re-checking the fiducial "
        f"{cfg.fiducial} the X was anchored to agrees by construction (circular)"
    )


def _uncommissioned_note(cfg: CameraConfig) -> str:
    return (
        f"second fiducial {cfg.verify_fiducial} has no reference (not commissioned): "
        "verified by the hold-out only"
    )


def _holdout_data(h: HoldoutResult) -> dict[str, object]:
    return {
        "passed": h.passed,
        "views": h.views,
        "consistency_mm": h.consistency_mm,
        "consistency_deg": h.consistency_deg,
        "reprojection_px": h.reprojection_px,
        "limits": {"mm": h.limit_mm, "deg": h.limit_deg, "px": h.limit_px},
    }


def _second_data(s: SecondFiducial) -> dict[str, object]:
    o = s.outcome
    axes = drift_axes_mm_deg(o)
    fl = o.floor
    return {
        "passed": s.passed,
        "fiducial": s.spec,
        "reference_version": s.reference_version,
        "verdict": o.verdict.value,
        "reason": None if o.reason is None else o.reason.value,
        "drift_mm": None if axes is None else axes[0],
        "drift_deg": None if axes is None else axes[1],
        "floor_translation_mm": None if fl is None else 1000.0 * fl.translation_worst_m,
        "floor_rotation_deg": None if fl is None else math.degrees(fl.rotation_worst_rad),
        "detail": o.detail,
    }


def _second_human(s: SecondFiducial) -> str:
    d = s.outcome.drift
    head = f"  second fiducial {s.spec} (reference v{s.reference_version}): "
    if d is None:
        return head + f"{s.outcome.verdict.value}: {s.outcome.detail}"
    return head + (
        f"{d.translation_mm:.3f} mm, {d.rotation_deg:.4f} deg from its reference "
        f"({s.outcome.verdict.value}; {s.outcome.detail})"
    )


def _holdout_human(h: HoldoutResult, measured_version: int) -> str:
    rp = "-" if h.reprojection_px is None else f"{h.reprojection_px:.2f}"
    return (
        f"  {h.views} hold-out views: consistency {h.consistency_mm:.2f} mm (limit "
        f"{h.limit_mm:.2f}), {h.consistency_deg:.3f} deg (limit {h.limit_deg:.3f}), "
        f"reprojection {rp} px (limit {h.limit_px:.2f}); limits from hand-eye "
        f"v{measured_version}"
    )
