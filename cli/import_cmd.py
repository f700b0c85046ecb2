"""``calwatch import KIND --camera S --lens L --format F FILE``: another tool's calibration.

easy_handeye2 / easy_handeye ``.calib``, MoveIt Calibration's launch file and a ROS 2
static-transform launch give a hand-eye; a bare ROS camera_info gives intrinsics. They hold no
residuals, so the version is stored *unmeasured* (graded ``imported-unmeasured``: usable and
activated, flagged in ``status``, ``show`` and the pick log until ``calibrate hand-eye`` or a
fiducial commissioning measures it). ``register`` stays the strict path: measured residuals only.
"""

from __future__ import annotations

from pathlib import Path

import click

from cli.context import CliContext
from cli.registry_opts import key_options, open_registry
from cli.render import emit, json_option, short_hash
from registry.artefacts import StreamKey
from registry.core.mount import Setup
from registry.io.files import FORMAT_LIMITS, read_text_bounded
from registry.io.foreign import (
    FOREIGN_FORMATS,
    ForeignOptions,
    check_foreign_format,
    import_foreign,
)
from registry.io.formats import FileFormat
from registry.registration import default_lineage, register_solution

__all__ = ["import_cmd"]

_FORMATS = sorted({f.value for formats in FOREIGN_FORMATS.values() for f in formats})


@click.command("import")
@key_options
@click.argument("file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--format",
    "fmt",
    required=True,
    type=click.Choice(_FORMATS),
    help="easy-handeye / moveit / ros2-launch / tf (hand-eye), camera-info (intrinsics).",
)
@click.option(
    "--setup",
    type=click.Choice([s.value for s in Setup]),
    default=None,
    help="How the camera is mounted (moveit, ros2-launch: the file does not say).",
)
@click.option("--robot", default=None, help="Robot name (hand-eye).")
@click.option("--cell", default=None, help="Cell name (hand-eye).")
@click.option("--intrinsics-version", type=int, default=None, help="Lineage; default: active.")
@click.option("--reason", default=None, help="Why this version.")
@click.option("--no-activate", is_flag=True, help="Store without activating.")
@json_option
@click.pass_obj
def import_cmd(
    obj: CliContext,
    /,
    key: StreamKey,
    file: Path,
    fmt: str,
    setup: str | None,
    robot: str | None,
    cell: str | None,
    intrinsics_version: int | None,
    reason: str | None,
    no_activate: bool,
    as_json: bool,
) -> None:
    """Import FILE made by another tool as the next version, unmeasured."""
    file_format = FileFormat(fmt)
    check_foreign_format(key.kind, file_format)
    text = read_text_bounded(file, FORMAT_LIMITS[file_format], f"{fmt} file")
    with open_registry(obj, create_default=True) as reg:
        opts = ForeignOptions(
            robot=robot,
            cell=cell,
            setup=Setup(setup) if setup else None,
            lineage=default_lineage(reg, key, intrinsics_version=intrinsics_version),
        )
        artefact = import_foreign(text, str(file), FileFormat(fmt), key, opts)
        done = register_solution(
            reg,
            artefact,
            reason=reason,
            default_reason=f"imported from {file.name} ({fmt})",
            activate=not no_activate,
        )
    result = done.stored_or_raise()
    v = result.version
    record = v.artefact.unmeasured

    def human() -> str:
        state = "active" if result.activated else "not activated"
        note = record.describe() if record else ""
        return (
            f"imported {key} version {v.version} {short_hash(v.content_hash)}: "
            f"gates {result.report.grade.value}; {state}\n  {note}"
        )

    emit(result, as_json, human)
    cam = dict(record.frames).get("cam") if record else None
    if cam is not None and "optical" not in cam:
        click.echo(
            f"calwatch: warning: the camera frame {cam!r} is not named *optical*: calwatch's cam "
            f"is the optical frame (OpenCV axes, +z out of the lens); if {cam!r} is a ROS body "
            "frame (+x forward), this X is off by that rotation",
            err=True,
        )
    if done.refusal is not None:
        raise done.refusal
