"""``calwatch register KIND --camera S --lens L FILE``: store the next version of a stream.

Residual options are generated from the residual models (``--rms-px``, ``--coverage``,
``--consistency-mean-mm``, ``--error-mm`` ...), so every residual field has exactly one option
and the help never drifts from the models.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, get_args

import click

from cli.context import CliContext
from cli.exit_codes import EXIT_CODES_HELP
from cli.registry_opts import key_options, open_registry
from cli.render import emit, json_option, short_hash
from registry.artefacts import ArtefactKind, Lineage, StreamKey
from registry.core.mount import Setup
from registry.errors import InvalidInput
from registry.io.files import FORMAT_LIMITS, read_text_bounded
from registry.io.formats import IMPORT_ONLY, FileFormat
from registry.io.importer import ImportOptions, import_artefact, residual_fields
from registry.registration import check_force_reason, default_lineage, register_solution

__all__ = ["register"]

_RESIDUAL_OPTIONS: dict[str, ArtefactKind] = {
    name: kind for kind in ArtefactKind for name in residual_fields(kind)
}


def _is_sequence(kind: ArtefactKind, name: str) -> bool:
    annotation = residual_fields(kind)[name].annotation
    return getattr(annotation, "__origin__", None) is tuple or tuple in get_args(annotation)


def _residual_options(fn: Any) -> Any:
    for name, kind in reversed(list(_RESIDUAL_OPTIONS.items())):
        field = residual_fields(kind)[name]
        extra = " (comma-separated)" if _is_sequence(kind, name) else ""
        doc = f"{kind} residual {name}{extra}."
        if field.description:
            doc = f"{kind} residual: {field.description}{extra}."
        fn = click.option(f"--{name.replace('_', '-')}", name, default=None, help=doc)(fn)
    return fn


def _given_residuals(kind: ArtefactKind, values: dict[str, str | None]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, text in values.items():
        if text is None:
            continue
        owner = _RESIDUAL_OPTIONS[name]
        if owner is not kind:
            raise InvalidInput(f"--{name.replace('_', '-')} is a {owner} residual, not {kind}")
        out[name] = (
            [v.strip() for v in text.split(",") if v.strip()] if _is_sequence(kind, name) else text
        )
    return out


@click.command(epilog=EXIT_CODES_HELP)
@key_options
@click.argument("file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--format",
    "fmt",
    type=click.Choice(
        [f.value for f in FileFormat if f is not FileFormat.OPENCV_JSON and f not in IMPORT_ONLY]
    ),
    default=FileFormat.CALWATCH_JSON.value,
    show_default=True,
    help="File format (opencv reads FileStorage YAML and JSON).",
)
@click.option("--setup", type=click.Choice([s.value for s in Setup]), default=None)
@click.option("--robot", default=None, help="Robot name (hand-eye from a tf line or pose).")
@click.option("--cell", default=None, help="Cell name (hand-eye from a tf line or pose).")
@click.option(
    "--pose-format",
    default=None,
    help="--format pose: the row's format (matrix, franka, xyz-quat-wxyz, xyz-quat-xyzw, "
    "xyz-rotvec, xyz-euler-ORDER-intrinsic|extrinsic-deg|rad, ur, kuka, abb, fanuc).",
)
@click.option("--units", type=click.Choice(["m", "mm"]), default=None, help="--format pose units.")
@click.option(
    "--target-spec", default=None, help="Board used (intrinsics), e.g. chessboard:9x6:0.025."
)
@click.option("--intrinsics-version", type=int, default=None, help="Lineage; default: active.")
@click.option("--hand-eye-version", type=int, default=None, help="Lineage; default: active.")
@click.option("--dataset-hash", default=None, help="Hash of the dataset it was solved from.")
@click.option("--reason", default=None, help="Why this version (required with --force).")
@click.option("--no-activate", is_flag=True, help="Store without activating.")
@click.option("--force", is_flag=True, help="Activate even if an acceptance gate fails.")
@_residual_options
@json_option
@click.pass_obj
def register(
    obj: CliContext,
    /,
    key: StreamKey,
    file: Path,
    fmt: str,
    setup: str | None,
    robot: str | None,
    cell: str | None,
    pose_format: str | None,
    units: str | None,
    target_spec: str | None,
    intrinsics_version: int | None,
    hand_eye_version: int | None,
    dataset_hash: str | None,
    reason: str | None,
    no_activate: bool,
    force: bool,
    as_json: bool,
    **residuals: str | None,
) -> None:
    """Register FILE as the next version of a stream (and activate it unless gates fail)."""
    check_force_reason(force, reason)
    file_format = FileFormat(fmt)
    text = read_text_bounded(file, FORMAT_LIMITS[file_format], f"{file_format} file")
    with open_registry(obj, create_default=True) as reg:
        lineage = Lineage()
        if file_format is not FileFormat.CALWATCH_JSON:
            lineage = default_lineage(
                reg,
                key,
                intrinsics_version=intrinsics_version,
                hand_eye_version=hand_eye_version,
            )
        elif intrinsics_version or hand_eye_version:
            lineage = Lineage(
                intrinsics_version=intrinsics_version, hand_eye_version=hand_eye_version
            )
        opts = ImportOptions(
            setup=Setup(setup) if setup else None,
            robot=robot,
            cell=cell,
            target_spec=target_spec,
            pose_format=pose_format,
            units=units,
            residuals=_given_residuals(key.kind, residuals),
            lineage=lineage,
        )
        imported = import_artefact(text, str(file), file_format, key, opts)
        done = register_solution(
            reg,
            imported.artefact,
            reason=reason,
            force=force,
            activate=not no_activate,
            dataset_hash=dataset_hash or imported.dataset_hash,
            software=imported.software,
            opencv=imported.opencv,
        )
    result = done.stored_or_raise()
    v = result.version
    event = result.event

    def human() -> str:
        gate = result.report.grade.value
        if result.report.failures:
            gate += f" ({'; '.join(result.report.failures)})"
        state = "active" if result.activated else f"not activated (active: {event.to_version})"
        return (
            f"registered {key} version {v.version} {short_hash(v.content_hash)}: "
            f"gates {gate}; {state}"
        )

    emit(result, as_json, human)
    if done.refusal is not None:
        raise done.refusal
