"""One stored version as the text of an interchange format (what ``calwatch export`` writes).

ROS-facing formats (tf, easy-handeye, moveit, ros2-launch) name frames by a
:class:`~registry.io.ros_frames.TfNames` mapping (``[registry] tf_*_frame``, or
``--parent-frame``/``--child-frame`` for the transform's own two frames). ``pose`` writes the
transform as one robot pose row in a stated pose format (hand-eye, grasp; refused for
intrinsics, which are no pose).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from registry.artefacts import (
    ArtefactVersion,
    GraspPayload,
    HandEyePayload,
    IntrinsicsPayload,
    IntrinsicsResiduals,
)
from registry.core.frames import FramedTransform
from registry.core.poses import PoseFormat
from registry.errors import InvalidInput
from registry.io.calwatch_json import dump_artefact_version
from registry.io.camera_info import write_camera_info
from registry.io.easy_handeye import write_easy_handeye
from registry.io.formats import FileFormat
from registry.io.moveit_calibration import write_moveit_launch
from registry.io.opencv_storage import write_opencv_storage
from registry.io.poses import format_pose_text
from registry.io.ros2_static import write_ros2_launch
from registry.io.ros_frames import TfNames
from registry.io.tf import format_static_transform

__all__ = ["ExportOptions", "export_text"]

_TRANSFORM_FORMATS = (
    FileFormat.TF,
    FileFormat.POSE,
    FileFormat.EASY_HANDEYE,
    FileFormat.MOVEIT,
    FileFormat.ROS2_LAUNCH,
)


@dataclass(frozen=True)
class ExportOptions:
    """``names``: the cell's TF names; ``parent_frame``/``child_frame`` override them for the
    exported transform; ``pose_format``/``units`` for ``--format pose``."""

    names: TfNames = field(default_factory=TfNames)
    parent_frame: str | None = None
    child_frame: str | None = None
    pose_format: str | None = None
    units: str | None = None

    def names_for(self, T: FramedTransform) -> TfNames:
        """:attr:`names` with the two frames of ``T`` overridden where the options say so."""
        names = self.names
        for frame, given in ((T.parent, self.parent_frame), (T.child, self.child_frame)):
            if given is not None:
                names = replace(names, extra=((frame, given), *names.extra))
        return names


def _transform_text(v: ArtefactVersion, fmt: FileFormat, opts: ExportOptions) -> str:
    p = v.artefact.payload
    if not isinstance(p, (HandEyePayload, GraspPayload)):
        extra = " (a pose row is a transform; export intrinsics as camera-info or opencv)"
        raise InvalidInput(
            f"--format {fmt} exports hand-eye and grasp, not {v.key.kind}"
            + (extra if fmt is FileFormat.POSE else "")
        )
    T = p.transform
    names = opts.names_for(T)
    if fmt is FileFormat.TF:
        return format_static_transform(T, names)
    if fmt is FileFormat.POSE:
        if not opts.pose_format:
            raise InvalidInput("--format pose needs --pose-format (e.g. xyz-quat-wxyz, ur, kuka)")
        fmt_ = PoseFormat.from_name(opts.pose_format)
        return f"# {T.name}, {v.key} version {v.version}\n" + format_pose_text(
            [T.matrix], fmt_, opts.units
        )
    if fmt is FileFormat.ROS2_LAUNCH:
        return write_ros2_launch(T, names, f"calwatch_{v.key.kind.value.replace('-', '_')}")
    if not isinstance(p, HandEyePayload):
        raise InvalidInput(f"--format {fmt} exports hand-eye, not {v.key.kind}")
    if fmt is FileFormat.MOVEIT:
        return write_moveit_launch(p.setup, T, names)
    name = f"calwatch_{v.key.camera}_v{v.version}"
    return write_easy_handeye(p.setup, T, names, name)


def export_text(v: ArtefactVersion, fmt: FileFormat, opts: ExportOptions | None = None) -> str:
    """``v`` as the text of ``fmt``; raise :class:`InvalidInput` where the kind has no such
    form (naming the formats it has)."""
    opts = opts or ExportOptions()
    p = v.artefact.payload
    if fmt is FileFormat.CALWATCH_JSON:
        return dump_artefact_version(v)
    if fmt in _TRANSFORM_FORMATS:
        return _transform_text(v, fmt, opts)
    if not isinstance(p, IntrinsicsPayload):
        raise InvalidInput(f"--format {fmt} exports intrinsics, not {v.key.kind}")
    if fmt is FileFormat.CAMERA_INFO:
        return write_camera_info(p, v.key.camera)
    res = v.artefact.measured
    measured = res if isinstance(res, IntrinsicsResiduals) else None
    return write_opencv_storage(
        p,
        rms_px=measured.rms_px if measured else None,
        per_view_px=measured.per_view_px if measured else (),
        views_used=measured.views_used if measured else None,
        json=fmt is FileFormat.OPENCV_JSON,
        comment={
            "calwatch_camera": v.key.camera,
            "calwatch_lens": v.key.lens,
            "calwatch_version": str(v.version),
            "calwatch_content_hash": v.content_hash,
        },
    )
