"""``calwatch monitor commission|check|history|reanchor|verify``: the fiducial monitor at the
command line (``reanchor`` and ``verify`` live in :mod:`cli.reanchor_cmd`)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any, TypeVar

import click

from cli.context import CliContext
from cli.exit_codes import EXIT_CODES_HELP, code_for_verdict, exit_with
from cli.reanchor_cmd import reanchor_command, verify_command
from cli.registry_opts import open_registry
from cli.render import emit, format_ns, json_option, table
from monitor.check.calibration import load_snapshot
from monitor.check.capture import open_configured_camera
from monitor.check.checks import CheckRunner, check_frame_count
from monitor.check.commission import Reference, predicted_floor
from monitor.check.commission import commission as run_commission
from monitor.check.store import CheckRecord, Trigger, list_checks
from monitor.config import CameraConfig, MonitorSettings, load_section
from registry.core.drift import threshold_warnings

__all__ = ["monitor"]

F = TypeVar("F", bound=Callable[..., Any])


def _camera_config(ctx: CliContext, serial: str) -> CameraConfig:
    return load_section(MonitorSettings, ctx.config_path).camera(serial)


def _frames_option(default: int | None, note: str) -> Callable[[F], F]:
    return click.option("--frames", type=int, default=default, help=f"Frames to grab ({note}).")


@click.group()
def monitor() -> None:
    """Fiducial drift monitor: commission the reference, run checks, list them, re-anchor X
    after a drift and verify it."""


monitor.add_command(reanchor_command)
monitor.add_command(verify_command)


@monitor.command()
@click.option("--camera", "serial", required=True, help="Camera serial from [monitor] cameras.")
@_frames_option(20, "default 20, at least 2")
@click.option("--reason", default="commissioning", show_default=True, help="Why (the event).")
@json_option
@click.pass_obj
def commission(ctx: CliContext, serial: str, frames: int, reason: str, as_json: bool) -> None:
    """Measure the fiducial through the active calibration set and register the reference."""
    cfg = _camera_config(ctx, serial)
    with open_registry(ctx) as registry, open_configured_camera(cfg) as cam:
        done = run_commission(cfg, cam, registry, time.time_ns(), frames=frames, reason=reason)
    m, fl = done.measurement, done.floor
    v = done.result.version
    data = {
        "camera": serial,
        "lens": cfg.lens,
        "version": v.version,
        "activated": done.result.activated,
        "frames_used": int(m.n_frames),
        "T_base_fid": m.T.to_dict(),
        "noise_translation_mm": 1000.0 * float(m.translation_sigma_m[-1]),
        "noise_rotation_deg": math.degrees(float(m.rotation_sigma_rad[-1])),
        "check_floor_translation_mm": 1000.0 * fl.translation_worst_m,
        "check_floor_rotation_deg": math.degrees(fl.rotation_worst_rad),
        "warnings": [w.message for w in done.warnings],
        "lineage": v.artefact.lineage.model_dump(),
        "verify_fiducial": None if done.verify is None else _second_data(done.verify),
    }

    def human() -> str:
        t = m.T.t * 1000.0
        lines = [
            f"fiducial-reference v{v.version} for camera {serial} lens {cfg.lens} "
            f"({'active' if done.result.activated else 'not activated'})",
            f"  T_base_fid t = [{t[0]:.2f}, {t[1]:.2f}, {t[2]:.2f}] mm from {m.n_frames} frames",
            f"  reference 1-sigma (worst axis): {data['noise_translation_mm']:.4f} mm, "
            f"{data['noise_rotation_deg']:.4f} deg",
            f"  check noise floor ({cfg.frames_per_check} frames, worst axis): "
            f"{data['check_floor_translation_mm']:.3f} mm, "
            f"{data['check_floor_rotation_deg']:.4f} deg",
            f"  through intrinsics v{v.artefact.lineage.intrinsics_version}, "
            f"hand-eye v{v.artefact.lineage.hand_eye_version}",
        ]
        lines += [f"warning: {w.message}" for w in done.warnings]
        if done.verify is not None:
            sv = done.verify
            lines += [
                f"second fiducial {cfg.verify_fiducial}: fiducial-reference "
                f"v{sv.result.version.version} (part verify, evidence for `monitor verify`)",
                f"  verify noise floor ({cfg.frames_per_check} frames, worst axis): "
                f"{1000.0 * sv.floor.translation_worst_m:.3f} mm, "
                f"{math.degrees(sv.floor.rotation_worst_rad):.4f} deg",
            ]
            lines += [f"warning: second fiducial: {w.message}" for w in sv.warnings]
        return "\n".join(lines)

    emit(data, as_json, human)


def _second_data(ref: Reference) -> dict[str, object]:
    m, fl = ref.measurement, ref.floor
    return {
        "version": ref.result.version.version,
        "T_base_fid": m.T.to_dict(),
        "noise_translation_mm": 1000.0 * float(m.translation_sigma_m[-1]),
        "noise_rotation_deg": math.degrees(float(m.rotation_sigma_rad[-1])),
        "verify_floor_translation_mm": 1000.0 * fl.translation_worst_m,
        "verify_floor_rotation_deg": math.degrees(fl.rotation_worst_rad),
        "warnings": [w.message for w in ref.warnings],
    }


def _record_human(r: CheckRecord) -> str:
    reason = f" ({r.reason.value})" if r.reason else ""
    lines = [f"camera {r.camera}: {r.verdict.value}{reason}"]
    if r.translation_drift_m is not None and r.rotation_drift_rad is not None:
        lines.append(
            f"  drift {1000.0 * r.translation_drift_m:.3f} mm, "
            f"{math.degrees(r.rotation_drift_rad):.4f} deg"
        )
    floor_mm = r.detail.get("floor_translation_worst_mm")
    floor_deg = r.detail.get("floor_rotation_worst_deg")
    if floor_mm is not None and floor_deg is not None:
        lines.append(f"  minimum detectable drift {floor_mm:.3f} mm, {floor_deg:.4f} deg")
    lines.append(
        f"  versions: intrinsics {_v(r.intrinsics_version)}, hand-eye {_v(r.hand_eye_version)}, "
        f"reference {_v(r.reference_version)}; frames used {r.frames_used}"
    )
    if r.detail.get("message"):
        lines.append(f"  {r.detail['message']}")
    return "\n".join(lines)


def _v(n: int | None) -> str:
    return "-" if n is None else f"v{n}"


@monitor.command(epilog=EXIT_CODES_HELP)
@click.option("--camera", "serial", required=True, help="Camera serial from [monitor] cameras.")
@_frames_option(None, "2-100; default frames_per_check")
@json_option
@click.pass_obj
def check(ctx: CliContext, serial: str, frames: int | None, as_json: bool) -> None:
    """Grab frames, compare the fiducial with its reference, store and print the verdict.

    Exits with the verdict's code: 0 ok, 10 warn, 11 alarm, 12 failed, 13 uncommissioned (the
    verdict is printed and stored first)."""
    cfg = _camera_config(ctx, serial)
    if frames is not None:
        check_frame_count(frames, "--frames")
    with open_registry(ctx) as registry, open_configured_camera(cfg) as cam:
        snap = load_snapshot(registry, cfg.serial, cfg.lens, time.time_ns())
        if snap.reference is not None:
            for w in threshold_warnings(cfg.thresholds(), predicted_floor(cfg, snap.reference)):
                click.echo(f"warning: camera {serial}: {w.message}", err=True)
        result = CheckRunner(cfg, cam, registry).run(Trigger.MANUAL, frames=frames)
    emit(result.record.to_json(), as_json, lambda: _record_human(result.record))
    exit_with(code_for_verdict(result.record.verdict))


@monitor.command()
@click.option("--camera", "serial", required=True, help="Camera serial.")
@click.option("--limit", type=click.IntRange(1, 100000), default=50, show_default=True)
@json_option
@click.pass_obj
def history(ctx: CliContext, serial: str, limit: int, as_json: bool) -> None:
    """Stored checks of a camera, newest first."""
    with open_registry(ctx) as registry:
        records = list_checks(registry.engine, serial, limit)

    def human() -> str:
        if not records:
            return f"no checks stored for camera {serial}"
        rows = [
            [
                format_ns(r.finished_ns),
                r.trigger.value,
                r.verdict.value,
                None if r.reason is None else r.reason.value,
                None if r.translation_drift_m is None else f"{1000 * r.translation_drift_m:.3f}",
                None
                if r.rotation_drift_rad is None
                else f"{math.degrees(r.rotation_drift_rad):.4f}",
                _v(r.intrinsics_version),
                _v(r.hand_eye_version),
                _v(r.reference_version),
            ]
            for r in records
        ]
        return table(
            [
                "finished",
                "trigger",
                "verdict",
                "reason",
                "drift_mm",
                "drift_deg",
                "intr",
                "he",
                "ref",
            ],
            rows,
        )

    emit([r.to_json() for r in records], as_json, human)
