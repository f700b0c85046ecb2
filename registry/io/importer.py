"""Turn a calibration file plus the user's options into an :class:`Artefact` to register.

Formats per kind: intrinsics from calwatch-json, camera-info or opencv (YAML/JSON); hand-eye and
grasp from calwatch-json, a tf line, or one robot pose row in a stated pose format (``--format
pose --pose-format kuka``; frames from the kind and setup); fiducial-reference from
calwatch-json. Residuals come from the file where it has them (calwatch JSON, OpenCV's
``avg_reprojection_error`` ...) and from options otherwise; options never silently replace what
the file states. Whatever is still missing is refused by name
(:class:`~registry.errors.MissingResiduals`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from pydantic import BaseModel, ValidationError

from registry.artefacts import (
    Artefact,
    ArtefactKind,
    FiducialReferenceResiduals,
    GraspPayload,
    GraspResiduals,
    HandEyePayload,
    HandEyeResiduals,
    IntrinsicsPayload,
    IntrinsicsResiduals,
    Lineage,
    StreamKey,
    describe_validation_error,
)
from registry.core.frames import FramedTransform
from registry.core.mount import Setup
from registry.core.plausible import translation_problem
from registry.core.poses import PoseFormat
from registry.errors import (
    InvalidArtefact,
    InvalidArtefactFile,
    InvalidInput,
    InvalidPoseFormat,
    MissingResiduals,
)
from registry.io.calwatch_json import load_calwatch_json
from registry.io.camera_info import read_camera_info
from registry.io.formats import FileFormat
from registry.io.opencv_storage import read_opencv_storage
from registry.io.poses import parse_pose_text
from registry.io.tf import parse_static_transform

__all__ = ["RESIDUAL_MODELS", "ImportOptions", "Imported", "import_artefact", "residual_fields"]

RESIDUAL_MODELS: dict[ArtefactKind, type[BaseModel]] = {
    ArtefactKind.INTRINSICS: IntrinsicsResiduals,
    ArtefactKind.HAND_EYE: HandEyeResiduals,
    ArtefactKind.GRASP: GraspResiduals,
    ArtefactKind.FIDUCIAL_REFERENCE: FiducialReferenceResiduals,
}

FORMATS: dict[ArtefactKind, tuple[FileFormat, ...]] = {
    ArtefactKind.INTRINSICS: (FileFormat.CALWATCH_JSON, FileFormat.CAMERA_INFO, FileFormat.OPENCV),
    ArtefactKind.HAND_EYE: (FileFormat.CALWATCH_JSON, FileFormat.TF, FileFormat.POSE),
    ArtefactKind.GRASP: (FileFormat.CALWATCH_JSON, FileFormat.TF, FileFormat.POSE),
    ArtefactKind.FIDUCIAL_REFERENCE: (FileFormat.CALWATCH_JSON,),
}


def residual_fields(kind: ArtefactKind) -> dict[str, Any]:
    """Residual field name -> pydantic FieldInfo for ``kind`` (without the ``kind`` tag)."""
    return {n: f for n, f in RESIDUAL_MODELS[kind].model_fields.items() if n != "kind"}


@dataclass(frozen=True)
class ImportOptions:
    """What the command line adds to a file: setup/robot/cell for a tf hand-eye, residuals,
    lineage, target spec."""

    setup: Setup | None = None
    robot: str | None = None
    cell: str | None = None
    target_spec: str | None = None
    pose_format: str | None = None
    units: str | None = None
    residuals: Mapping[str, Any] = field(default_factory=dict)
    lineage: Lineage = field(default_factory=Lineage)


@dataclass(frozen=True)
class Imported:
    artefact: Artefact
    dataset_hash: str | None = None
    software: str | None = None
    opencv: str | None = None


def _residuals(kind: ArtefactKind, from_file: dict[str, Any], opts: ImportOptions) -> Any:
    fields = residual_fields(kind)
    unknown = sorted(set(opts.residuals) - set(fields))
    if unknown:
        raise InvalidInput(
            f"residual option(s) {', '.join(unknown)} do not belong to {kind}; "
            f"{kind} residuals are {', '.join(fields)}"
        )
    clash = sorted(n for n in opts.residuals if from_file.get(n) is not None)
    if clash:
        raise InvalidInput(f"the file already states {', '.join(clash)}: do not pass them again")
    values = {k: v for k, v in from_file.items() if v is not None} | dict(opts.residuals)
    missing = [n for n, f in fields.items() if f.is_required() and n not in values]
    if missing:
        raise MissingResiduals(kind.value, missing)
    try:
        return RESIDUAL_MODELS[kind].model_validate(values)
    except ValidationError as exc:
        raise InvalidArtefact(f"{kind} residuals: {describe_validation_error(exc)}") from exc


def _build(key: StreamKey, payload: Any, residuals: Any, lineage: Lineage) -> Artefact:
    try:
        return Artefact(key=key, payload=payload, residuals=residuals, lineage=lineage)
    except ValidationError as exc:
        raise InvalidArtefact(describe_validation_error(exc)) from exc


def import_artefact(
    text: str, source: str, fmt: FileFormat, key: StreamKey, opts: ImportOptions
) -> Imported:
    """Read ``text`` (file ``source``) in ``fmt`` as the next artefact of stream ``key``."""
    if fmt not in FORMATS[key.kind]:
        allowed = ", ".join(f.value for f in FORMATS[key.kind])
        raise InvalidInput(f"{key.kind} artefacts are read from {allowed}, not {fmt}")
    if fmt is FileFormat.CALWATCH_JSON:
        return _from_calwatch_json(text, source, key, opts)
    if fmt in (FileFormat.TF, FileFormat.POSE):
        return Imported(_from_transform(text, source, fmt, key, opts))
    if fmt is FileFormat.CAMERA_INFO:
        payload: IntrinsicsPayload = read_camera_info(text, source).payload
        hints: dict[str, Any] = {}
    else:
        calib = read_opencv_storage(text, source)
        payload = calib.payload
        hints = {
            "rms_px": calib.rms_px,
            "per_view_px": calib.per_view_px,
            "views_used": calib.views_used,
        }
    if opts.target_spec:
        payload = payload.model_copy(update={"target_spec": opts.target_spec})
    return Imported(_build(key, payload, _residuals(key.kind, hints, opts), opts.lineage))


def _pose_transform(text: str, source: str, key: StreamKey, opts: ImportOptions) -> FramedTransform:
    """The one pose row of ``text`` as the stream's transform (frames from kind and setup)."""
    if not opts.pose_format:
        raise InvalidInput("--format pose needs --pose-format (e.g. xyz-quat-wxyz, ur, kuka)")
    fmt = PoseFormat.from_name(opts.pose_format)
    try:
        rows = parse_pose_text(text, fmt, opts.units, source=source)
    except InvalidPoseFormat as exc:
        raise InvalidArtefactFile(source, str(exc)) from exc
    if len(rows) != 1:
        raise InvalidArtefactFile(source, f"expected one pose row, found {len(rows)}")
    # A registered pose is a stored transform: bounded by a cell, said in the units written.
    implausible = translation_problem(rows[0][:3, 3], fmt.units_or(opts.units).value)
    if implausible is not None:
        raise InvalidArtefactFile(source, implausible)
    if key.kind is ArtefactKind.GRASP:
        parent, child = "obj", "grasp"
    elif opts.setup is None:
        raise InvalidInput("a hand-eye pose needs --setup eye-in-hand|eye-to-hand")
    else:
        parent = "flange" if opts.setup is Setup.EYE_IN_HAND else "base"
        child = "cam"
    try:
        return FramedTransform(parent, child, rows[0])
    except InvalidInput as exc:
        raise InvalidArtefactFile(source, str(exc)) from exc


def _from_transform(
    text: str, source: str, fmt: FileFormat, key: StreamKey, opts: ImportOptions
) -> Artefact:
    if fmt is FileFormat.TF:
        T = parse_static_transform(text, source)
    else:
        T = _pose_transform(text, source, key, opts)
    payload: HandEyePayload | GraspPayload
    try:
        if key.kind is ArtefactKind.HAND_EYE:
            if opts.setup is None or not opts.robot or not opts.cell:
                raise InvalidInput(
                    f"a hand-eye from --format {fmt} needs --setup, --robot and --cell"
                )
            payload = HandEyePayload(
                setup=opts.setup, transform=T, robot=opts.robot, cell=opts.cell
            )
        else:
            payload = GraspPayload(transform=T, part=key.part or "", gripper=key.gripper)
    except ValidationError as exc:
        raise InvalidArtefact(describe_validation_error(exc)) from exc
    return _build(key, payload, _residuals(key.kind, {}, opts), opts.lineage)


def _from_calwatch_json(text: str, source: str, key: StreamKey, opts: ImportOptions) -> Imported:
    loaded = load_calwatch_json(text, source)
    art = loaded.artefact
    if art.key != key:
        raise InvalidInput(f"{source} holds a {art.key}, but the command names a {key}")
    if (
        opts.setup is not None
        and isinstance(art.payload, HandEyePayload)
        and opts.setup is not art.payload.setup
    ):
        raise InvalidInput(f"{source} is {art.payload.setup}, --setup says {opts.setup}")
    if art.residuals is None:
        art = _build(key, art.payload, _residuals(key.kind, {}, opts), art.lineage)
    elif opts.residuals:
        raise InvalidInput(f"{source} already holds residuals: do not pass residual options")
    if opts.lineage != Lineage() and opts.lineage != art.lineage:
        raise InvalidInput(
            f"{source} states lineage {art.lineage.model_dump()}, the options say "
            f"{opts.lineage.model_dump()}"
        )
    if art.lineage == Lineage() and opts.lineage != Lineage():
        art = _build(key, art.payload, art.residuals, opts.lineage)
    prov = loaded.provenance
    if prov is None:
        return Imported(art)
    return Imported(
        art,
        dataset_hash=prov.dataset_hash,
        software=prov.software_version,
        opencv=prov.opencv_version,
    )
