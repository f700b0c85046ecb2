"""Registry commands: list, show, history, activate, rollback, diff, export, active, status."""

from __future__ import annotations

import click

from cli.context import CliContext
from cli.exit_codes import EXIT_CODES_HELP, ExitCode, exit_with
from cli.registry_opts import db_target, key_options, open_registry, parse_kind
from cli.render import emit, format_ns, json_option, parse_iso_ns, short_hash, table
from registry.artefacts import (
    ArtefactVersion,
    HandEyePayload,
    IntrinsicsPayload,
    StreamKey,
)
from registry.diff import WORKING_DISTANCE_M, IntrinsicsDiff, TransformDiff, diff_versions
from registry.errors import InvalidInput
from registry.history import Event
from registry.io.exporter import ExportOptions, export_text
from registry.io.formats import FileFormat
from registry.io.output import write_text_atomic
from registry.io.tf import format_static_transform
from registry.version_flags import (
    provisional_reason,
    stale_reason,
    stream_status,
    unmeasured_reason,
)

__all__ = [
    "activate",
    "active",
    "diff",
    "export",
    "history",
    "list_cmd",
    "rollback",
    "show",
    "status",
]


def _version_row(v: ArtefactVersion) -> list[object]:
    k = v.key
    return [
        k.kind.value,
        k.camera,
        k.lens,
        k.part,
        v.version,
        v.status.value,
        format_ns(v.provenance.created_ns),
        v.provenance.author,
        short_hash(v.content_hash),
        v.provenance.reason,
    ]


_VERSION_HEADERS = [
    "kind",
    "camera",
    "lens",
    "part",
    "ver",
    "status",
    "created",
    "author",
    "hash",
    "reason",
]


@click.command("list")
@click.option("--camera", default=None, help="Only this camera serial.")
@click.option("--kind", default=None, help="Only this kind.")
@json_option
@click.pass_obj
def list_cmd(obj: CliContext, camera: str | None, kind: str | None, as_json: bool) -> None:
    """List every version of every stream (filtered by camera and kind)."""
    wanted = parse_kind(kind) if kind else None
    with open_registry(obj) as reg:
        found = [v for k in reg.streams(camera=camera, kind=wanted) for v in reg.versions(k)]
    emit(found, as_json, lambda: table(_VERSION_HEADERS, [_version_row(v) for v in found]))


def _describe(v: ArtefactVersion, stale: str | None) -> str:
    p, prov = v.artefact.payload, v.provenance
    lines = [
        f"{v.key} version {v.version} [{v.status.value}]" + (f" STALE: {stale}" if stale else ""),
        f"  hash      {v.content_hash}",
        f"  created   {format_ns(prov.created_ns)} by {prov.author}: {prov.reason}",
        f"  software  {prov.software_version}, {prov.opencv_version}",
    ]
    if prov.dataset_hash:
        lines.append(f"  dataset   {prov.dataset_hash}")
    if v.gate_failures:
        lines.append(f"  gates     failed: {'; '.join(v.gate_failures)}")
    lin = v.artefact.lineage
    if lin.intrinsics_version or lin.hand_eye_version:
        lines.append(
            f"  lineage   intrinsics v{lin.intrinsics_version}"
            + (f", hand-eye v{lin.hand_eye_version}" if lin.hand_eye_version else "")
            + (
                f", re-anchors hand-eye v{lin.previous_hand_eye_version} to fiducial reference "
                f"v{lin.fiducial_reference_version} (check #{lin.check_id})"
                if lin.previous_hand_eye_version
                else ""
            )
        )
    if isinstance(p, IntrinsicsPayload):
        K = p.K
        lines += [
            f"  image     {p.image_width_px}x{p.image_height_px} px",
            f"  K         fx {K[0][0]!r} fy {K[1][1]!r} cx {K[0][2]!r} cy {K[1][2]!r}",
            f"  dist      {p.distortion_model.value} {list(p.distortion)}",
        ]
    else:
        T = p.transform
        x, y, z = (T.t * 1000.0).tolist()
        lines.append(
            f"  {T.name:9} t [{x:.3f}, {y:.3f}, {z:.3f}] mm; "
            f"tf {format_static_transform(T).strip()}"
        )
        if isinstance(p, HandEyePayload):
            lines.append(f"  setup     {p.setup.value}, robot {p.robot}, cell {p.cell}")
    unmeasured = v.artefact.unmeasured
    if unmeasured is not None:
        lines.append(f"  residuals UNMEASURED: {unmeasured.describe()}")
    elif v.artefact.residuals is not None:
        res = v.artefact.residuals.model_dump(exclude={"kind"})
        lines.append("  residuals " + ", ".join(f"{k}={val}" for k, val in res.items()))
    return "\n".join(lines)


@click.command()
@key_options
@click.option("--version", "number", type=int, default=None, help="Default: active, else latest.")
@json_option
@click.pass_obj
def show(
    obj: CliContext,
    key: StreamKey,
    number: int | None,
    as_json: bool,
) -> None:
    """Show one version in full."""
    with open_registry(obj) as reg:
        v = reg.get(key, number)
        stale = stale_reason(reg, v) if v.status.value == "active" else None
        unmeasured = unmeasured_reason(reg, v)
        provisional = provisional_reason(reg, v)
    emit(
        {"version": v, "stale": stale, "unmeasured": unmeasured, "provisional": provisional},
        as_json,
        lambda: _describe(v, stale) + (f"\n  PROVISIONAL: {provisional}" if provisional else ""),
    )


def _event_row(e: Event) -> list[object]:
    return [
        format_ns(e.at_ns),
        e.action.value,
        e.version,
        e.from_version,
        e.to_version,
        "yes" if e.forced else "",
        e.author,
        e.reason,
    ]


@click.command()
@key_options
@json_option
@click.pass_obj
def history(
    obj: CliContext,
    key: StreamKey,
    as_json: bool,
) -> None:
    """Every event of a stream: register, activate, rollback (who, when, from, to, why)."""
    with open_registry(obj) as reg:
        events = reg.history(key)
    headers = ["at", "action", "ver", "from", "to", "forced", "author", "reason"]
    emit(events, as_json, lambda: table(headers, [_event_row(e) for e in events]))


@click.command()
@key_options
@click.option("--version", "number", type=int, required=True)
@click.option("--reason", required=True, help="Why the active version changes.")
@click.option("--force", is_flag=True, help="Activate a version that failed a gate.")
@json_option
@click.pass_obj
def activate(
    obj: CliContext,
    key: StreamKey,
    number: int,
    reason: str,
    force: bool,
    as_json: bool,
) -> None:
    """Make a version the active one (an event)."""
    with open_registry(obj) as reg:
        e = reg.activate(key, number, reason=reason, force=force)
    emit(e, as_json, lambda: f"{key}: active {e.from_version} -> {e.to_version}")


@click.command()
@key_options
@click.option(
    "--to", "to", type=int, default=None, help="Version to go back to (default: previous)."
)
@click.option("--reason", required=True, help="Why.")
@json_option
@click.pass_obj
def rollback(
    obj: CliContext,
    key: StreamKey,
    to: int | None,
    reason: str,
    as_json: bool,
) -> None:
    """Go back to the previously active version (or --to N); itself an event."""
    with open_registry(obj) as reg:
        e = reg.rollback(key, to=to, reason=reason)
    emit(e, as_json, lambda: f"{key}: rolled back {e.from_version} -> {e.to_version}")


def _diff_text(d: IntrinsicsDiff | TransformDiff) -> str:
    if isinstance(d, IntrinsicsDiff):
        dd = (
            "models differ"
            if d.d_distortion is None
            else ", ".join(f"{x:+.6g}" for x in d.d_distortion)
        )
        return "\n".join(
            [
                f"v{d.a} -> v{d.b}",
                f"  ΔK        fx {d.d_fx_px:+.4f}  fy {d.d_fy_px:+.4f}  "
                f"cx {d.d_cx_px:+.4f}  cy {d.d_cy_px:+.4f} px",
                f"  Δdist     {dd}",
                f"  pixels    max {d.displacement_max_px:.4f} px, rms "
                f"{d.displacement_rms_px:.4f} px (undistort with A, project with B)",
            ]
        )
    dx, dy, dz = d.d_translation_mm
    lines = [
        f"v{d.a} -> v{d.b} ({d.frames})",
        f"  Δt        {d.translation_mm:.3f} mm  [{dx:+.3f}, {dy:+.3f}, {dz:+.3f}]",
        f"  Δrotation {d.rotation_deg:.4f} deg",
    ]
    if d.displacement_at_working_distance_mm is not None:
        lines.append(
            f"  at {d.working_distance_m} m on the optical axis: "
            f"{d.displacement_at_working_distance_mm:.3f} mm"
        )
    return "\n".join(lines)


@click.command()
@key_options
@click.argument("a", type=int)
@click.argument("b", type=int)
@click.option(
    "--working-distance-m",
    type=float,
    default=WORKING_DISTANCE_M,
    show_default=True,
    help="Hand-eye: distance along the optical axis for the displacement.",
)
@json_option
@click.pass_obj
def diff(
    obj: CliContext,
    key: StreamKey,
    a: int,
    b: int,
    working_distance_m: float,
    as_json: bool,
) -> None:
    """What changes from version A to version B (ΔK, Δdist, pixels; ΔX in mm and deg)."""
    with open_registry(obj) as reg:
        va, vb = reg.get(key, a), reg.get(key, b)
    d = diff_versions(va, vb, working_distance_m)
    emit(d, as_json, lambda: _diff_text(d))


@click.command()
@key_options
@click.option("--version", "number", type=int, default=None, help="Default: active, else latest.")
@click.option(
    "--format",
    "fmt",
    required=True,
    type=click.Choice([f.value for f in FileFormat]),
    help="calwatch-json (any kind), camera-info / opencv / opencv-json (intrinsics), "
    "tf / pose / ros2-launch (hand-eye, grasp), easy-handeye / moveit (hand-eye).",
)
@click.option(
    "-o",
    "--output",
    default=None,
    help="File to write (atomically: the old file or the whole new one, never half).",
)
@click.option(
    "--parent-frame",
    default=None,
    help="ROS-facing formats: TF name of the transform's parent (default [registry] tf_*_frame).",
)
@click.option(
    "--child-frame",
    default=None,
    help="ROS-facing formats: TF name of the transform's child (default [registry] tf_*_frame).",
)
@click.option(
    "--pose-format",
    default=None,
    help="--format pose: the row's format (xyz-quat-wxyz, xyz-quat-xyzw, ur, kuka, abb, ...).",
)
@click.option("--units", type=click.Choice(["m", "mm"]), default=None, help="--format pose units.")
@click.pass_obj
def export(
    obj: CliContext,
    key: StreamKey,
    number: int | None,
    fmt: str,
    output: str | None,
    parent_frame: str | None,
    child_frame: str | None,
    pose_format: str | None,
    units: str | None,
) -> None:
    """Export a version as a file (stdout without -o)."""
    file_format = FileFormat(fmt)
    if file_format is not FileFormat.POSE and (pose_format or units):
        raise InvalidInput("--pose-format and --units belong to --format pose")
    _, settings = db_target(obj)
    opts = ExportOptions(
        names=settings.tf_names(key.camera),
        parent_frame=parent_frame,
        child_frame=child_frame,
        pose_format=pose_format,
        units=units,
    )
    with open_registry(obj) as reg:
        v = reg.get(key, number)
    text = export_text(v, file_format, opts)
    if output is None:
        click.echo(text, nl=False)
    else:
        write_text_atomic(output, text)
        click.echo(f"wrote {key} version {v.version} as {fmt} to {output}", err=True)


def _flags(stale: str | None, unmeasured: str | None, provisional: str | None = None) -> str | None:
    """The flags column: STALE, UNMEASURED and PROVISIONAL with their reasons."""
    flags = [
        f"STALE: {stale}" if stale else "",
        f"UNMEASURED: {unmeasured}" if unmeasured else "",
        f"PROVISIONAL: {provisional}" if provisional else "",
    ]
    return "; ".join(f for f in flags if f) or None


@click.command()
@click.option("--camera", required=True, help="Camera serial.")
@click.option("--at", "at", default=None, help="ISO 8601 time with offset (default: now).")
@json_option
@click.pass_obj
def active(obj: CliContext, camera: str, at: str | None, as_json: bool) -> None:
    """Every stream of a camera with the version active at a time."""
    t_ns = parse_iso_ns(at) if at else None
    with open_registry(obj) as reg:
        found = reg.active_set_at(camera, t_ns)
        stale = {v.key: stale_reason(reg, v, t_ns) for v in found}
        unmeasured = {v.key: unmeasured_reason(reg, v) for v in found}
    rows = [
        [
            v.key.kind.value,
            v.key.lens,
            v.key.part,
            v.version,
            short_hash(v.content_hash),
            _flags(stale[v.key], unmeasured[v.key]),
        ]
        for v in found
    ]
    when = at or "now"
    data = {
        "camera": camera,
        "at_ns": t_ns,
        "active": [
            {"version": v, "stale": stale[v.key], "unmeasured": unmeasured[v.key]} for v in found
        ],
    }

    def human() -> str:
        if not found:
            return f"camera {camera}: nothing active at {when}"
        head = f"camera {camera}, active at {when}:\n"
        return head + table(["kind", "lens", "part", "ver", "hash", "flags"], rows)

    emit(data, as_json, human)


@click.command(epilog=EXIT_CODES_HELP)
@json_option
@click.pass_obj
def status(obj: CliContext, as_json: bool) -> None:
    """Streams, active versions, stale and rejected flags.

    Exits 10 (warn) when an active calibration is stale (solved under other intrinsics than the
    active ones), else 0."""
    with open_registry(obj) as reg:
        found = stream_status(reg)
    rows = [
        [
            s.key.kind.value,
            s.key.camera,
            s.key.lens,
            s.key.part,
            s.active,
            s.latest,
            ",".join(map(str, s.rejected)) or None,
            _flags(s.stale, s.unmeasured, s.provisional),
        ]
        for s in found
    ]
    headers = ["kind", "camera", "lens", "part", "active", "latest", "rejected", "flags"]
    emit(found, as_json, lambda: table(headers, rows) if found else "registry is empty")
    exit_with(ExitCode.WARN if any(s.stale for s in found) else ExitCode.OK)
