"""Calibrations made by other tools, imported as *unmeasured* artefacts.

easy_handeye2 / easy_handeye, MoveIt Calibration and a ROS 2 static-transform launch give a
hand-eye X; a bare ROS camera_info gives intrinsics. None of them carries the residuals the
registry is built on, so none is invented: the artefact's residuals are
:class:`~registry.artefacts.Unmeasured` (every field unknown, the tool, the file, and how the
file's frame names map onto calwatch's), which the gates grade ``imported-unmeasured``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pydantic import ValidationError

from registry.artefacts import (
    Artefact,
    ArtefactKind,
    HandEyePayload,
    Lineage,
    StreamKey,
    Unmeasured,
    describe_validation_error,
)
from registry.core.mount import Setup
from registry.errors import InvalidArtefact, InvalidInput
from registry.io.camera_info import read_camera_info
from registry.io.easy_handeye import read_easy_handeye
from registry.io.formats import FileFormat
from registry.io.moveit_calibration import read_moveit_launch
from registry.io.ros2_static import read_ros2_launch, read_tf_line
from registry.io.ros_frames import RosHandEye

__all__ = ["FOREIGN_FORMATS", "ForeignOptions", "check_foreign_format", "import_foreign"]

FOREIGN_FORMATS: dict[ArtefactKind, tuple[FileFormat, ...]] = {
    ArtefactKind.HAND_EYE: (
        FileFormat.EASY_HANDEYE,
        FileFormat.MOVEIT,
        FileFormat.ROS2_LAUNCH,
        FileFormat.TF,
    ),
    ArtefactKind.INTRINSICS: (FileFormat.CAMERA_INFO,),
}

_ORIGIN = {
    FileFormat.EASY_HANDEYE: "easy_handeye2",
    FileFormat.MOVEIT: "moveit_calibration",
    FileFormat.ROS2_LAUNCH: "ros2-static-transform",
    FileFormat.CAMERA_INFO: "camera_info",
    FileFormat.TF: "static-transform-line",
}


@dataclass(frozen=True)
class ForeignOptions:
    """What the file cannot say: the robot and cell, the setup where the file has no flag
    (MoveIt, ROS 2 launch), and the intrinsics version X is to be used with."""

    robot: str | None = None
    cell: str | None = None
    setup: Setup | None = None
    lineage: Lineage = field(default_factory=Lineage)


def _hand_eye(text: str, source: str, fmt: FileFormat, opts: ForeignOptions) -> RosHandEye:
    if fmt is FileFormat.EASY_HANDEYE:
        found = read_easy_handeye(text, source)
        if opts.setup is not None and opts.setup is not found.setup:
            raise InvalidInput(f"{source} is {found.setup}, --setup says {opts.setup}")
        return found
    if opts.setup is None:
        raise InvalidInput(
            f"a {fmt} file does not say how the camera is mounted: pass --setup "
            "eye-in-hand|eye-to-hand"
        )
    if fmt is FileFormat.MOVEIT:
        return read_moveit_launch(text, source, opts.setup)
    if fmt is FileFormat.TF:
        return read_tf_line(text, source, opts.setup)
    return read_ros2_launch(text, source, opts.setup)


def check_foreign_format(kind: ArtefactKind, fmt: FileFormat) -> None:
    """Raise :class:`InvalidInput` unless ``calwatch import`` reads ``kind`` from ``fmt``."""
    if fmt not in FOREIGN_FORMATS.get(kind, ()):
        readable = "; ".join(
            f"{k} from {', '.join(f.value for f in formats)}"
            for k, formats in FOREIGN_FORMATS.items()
        )
        raise InvalidInput(f"calwatch import reads {readable}: not {kind} from {fmt}")


def import_foreign(
    text: str, source: str, fmt: FileFormat, key: StreamKey, opts: ForeignOptions
) -> Artefact:
    """``text`` (file ``source``, another tool's ``fmt``) as an unmeasured artefact of ``key``."""
    check_foreign_format(key.kind, fmt)
    try:
        if key.kind is ArtefactKind.INTRINSICS:
            info = read_camera_info(text, source)
            return Artefact(
                key=key,
                payload=info.payload,
                residuals=Unmeasured.of(key.kind, _ORIGIN[fmt], source),
                lineage=opts.lineage,
            )
        if not opts.robot or not opts.cell:
            raise InvalidInput(f"an imported hand-eye needs --robot and --cell ({source})")
        he = _hand_eye(text, source, fmt, opts)
        payload = HandEyePayload(
            setup=he.setup, transform=he.transform, robot=opts.robot, cell=opts.cell
        )
        return Artefact(
            key=key,
            payload=payload,
            residuals=Unmeasured.of(key.kind, _ORIGIN[fmt], source, he.frames),
            lineage=opts.lineage,
        )
    except ValidationError as exc:
        raise InvalidArtefact(describe_validation_error(exc)) from exc
