"""Channels, schemas and message builders of a pick-log file.

Protobuf schemas are the Foxglove ones, registered under the exact names Foxglove recognises
(``foxglove.CompressedImage``, ``foxglove.ImageAnnotations``, ``foxglove.PoseInFrame``,
``foxglove.FrameTransform``, ``foxglove.CameraCalibration``) with their FileDescriptorSet, so
Foxglove and any protobuf reader decode them from the file alone. The pick record is JSON with its
JSON Schema (``calwatch.PickRecord``).

Foxglove frame ids: ``base``, ``flange``, ``obj``, ``grasp`` and ``cam-<serial>`` (one camera frame
per camera, so several cameras can share a file).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations
from foxglove_schemas_protobuf.Point2_pb2 import Point2
from foxglove_schemas_protobuf.PointsAnnotation_pb2 import PointsAnnotation
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.writer import Writer
from mcap_protobuf.schema import build_file_descriptor_set
from numpy.typing import NDArray

from monitor.picklog.calibration import CalibrationSet
from monitor.picklog.palette import Palette
from monitor.picklog.record import PickRecord
from registry.core.frames import FramedTransform

__all__ = [
    "PICK_RECORD_SCHEMA_NAME",
    "PROTOBUF_SCHEMAS",
    "Channels",
    "Topics",
    "camera_calibration_message",
    "camera_frame_id",
    "frame_transform_message",
    "image_annotations_message",
    "image_message",
    "pose_in_frame_message",
    "register_channels",
]

PICK_RECORD_SCHEMA_NAME = "calwatch.PickRecord"

PROTOBUF_SCHEMAS: dict[str, Any] = {
    cls.DESCRIPTOR.full_name: cls
    for cls in (CompressedImage, ImageAnnotations, PoseInFrame, FrameTransform, CameraCalibration)
}
"""Foxglove schema name -> protobuf message class."""


def camera_frame_id(serial: str) -> str:
    """The Foxglove frame id of a camera's optical frame."""
    return f"cam-{serial}"


class Topics:
    """Topic names (one set per file; camera topics per serial)."""

    RECORD = "/pick/record"
    T_CAM_OBJ = "/pick/T_cam_obj"
    T_BASE_OBJ = "/pick/T_base_obj"
    T_BASE_GRASP = "/pick/T_base_grasp"
    TF = "/tf"

    @staticmethod
    def image(serial: str) -> str:
        return f"/cam/{serial}/image"

    @staticmethod
    def annotations(serial: str) -> str:
        return f"/cam/{serial}/annotations"

    @staticmethod
    def calibration(serial: str) -> str:
        return f"/cam/{serial}/calibration"


@dataclass(frozen=True)
class Channels:
    """Channel ids of one open file, by topic."""

    by_topic: dict[str, int]

    def __getitem__(self, topic: str) -> int:
        return self.by_topic[topic]


def register_channels(writer: Writer, serials: Iterable[str]) -> Channels:
    """Register every schema and channel of a pick-log file for the cameras ``serials``."""
    schema_ids = {
        name: writer.register_schema(
            name=name,
            encoding="protobuf",
            data=build_file_descriptor_set(cls).SerializeToString(),
        )
        for name, cls in PROTOBUF_SCHEMAS.items()
    }
    record_schema = json.dumps(PickRecord.model_json_schema(), sort_keys=True).encode()
    record_id = writer.register_schema(
        name=PICK_RECORD_SCHEMA_NAME, encoding="jsonschema", data=record_schema
    )
    topics: dict[str, int] = {}

    def add(topic: str, schema: str) -> None:
        if schema == PICK_RECORD_SCHEMA_NAME:
            topics[topic] = writer.register_channel(topic, "json", record_id)
        else:
            topics[topic] = writer.register_channel(topic, "protobuf", schema_ids[schema])

    add(Topics.RECORD, PICK_RECORD_SCHEMA_NAME)
    add(Topics.T_CAM_OBJ, "foxglove.PoseInFrame")
    add(Topics.T_BASE_OBJ, "foxglove.PoseInFrame")
    add(Topics.T_BASE_GRASP, "foxglove.PoseInFrame")
    add(Topics.TF, "foxglove.FrameTransform")
    for serial in serials:
        add(Topics.calibration(serial), "foxglove.CameraCalibration")
        add(Topics.annotations(serial), "foxglove.ImageAnnotations")
        add(Topics.image(serial), "foxglove.CompressedImage")
    return Channels(topics)


def _stamp(time_ns: int) -> Timestamp:
    return Timestamp(seconds=time_ns // 1_000_000_000, nanos=time_ns % 1_000_000_000)


def _q_xyzw(R: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w), w >= 0, of rotation ``R`` (3, 3) by Shepperd's method.

    Here rather than :func:`registry.core.rotations.q_xyzw_from_R` because SciPy's
    ``Rotation.from_matrix`` costs ~0.3 ms a call and a pick converts six poses."""
    m = R.tolist()
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = ((m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, s / 4)
    elif m[0][0] >= m[1][1] and m[0][0] >= m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[0][0] - m[1][1] - m[2][2])
        q = (s / 4, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s, (m[2][1] - m[1][2]) / s)
    elif m[1][1] >= m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[1][1] - m[0][0] - m[2][2])
        q = ((m[0][1] + m[1][0]) / s, s / 4, (m[1][2] + m[2][1]) / s, (m[0][2] - m[2][0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2][2] - m[0][0] - m[1][1])
        q = ((m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, s / 4, (m[1][0] - m[0][1]) / s)
    n = math.sqrt(sum(v * v for v in q))
    sign = -1.0 if q[3] < 0 else 1.0
    x, y, z, w = (sign * v / n for v in q)
    return x, y, z, w


def _pose(T: FramedTransform) -> Pose:
    x, y, z, w = _q_xyzw(T.R)
    tx, ty, tz = (float(v) for v in T.t)
    return Pose(
        position=Vector3(x=tx, y=ty, z=tz),
        orientation=Quaternion(x=float(x), y=float(y), z=float(z), w=float(w)),
    )


def _foxglove_frame(frame: str, serial: str, names: Mapping[str, str] | None = None) -> str:
    if frame == "cam":  # the camera's own TF name where configured, else unique per serial
        return (names or {}).get("cam") or camera_frame_id(serial)
    return (names or {}).get(frame, frame)


def pose_in_frame_message(
    T: FramedTransform, time_ns: int, serial: str, names: Mapping[str, str] | None = None
) -> bytes:
    """``T_parent_child`` as a ``foxglove.PoseInFrame`` in the parent's Foxglove frame
    (``names``: calwatch frame -> the cell's TF name, ``CalibrationSet.tf_frames``)."""
    msg = PoseInFrame(
        timestamp=_stamp(time_ns),
        frame_id=_foxglove_frame(T.parent, serial, names),
        pose=_pose(T),
    )
    return bytes(msg.SerializeToString())


def frame_transform_message(
    T: FramedTransform, time_ns: int, serial: str, names: Mapping[str, str] | None = None
) -> bytes:
    """``T_parent_child`` as a ``foxglove.FrameTransform`` (parent -> child), frames renamed
    by ``names`` as in :func:`pose_in_frame_message`."""
    pose = _pose(T)
    msg = FrameTransform(
        timestamp=_stamp(time_ns),
        parent_frame_id=_foxglove_frame(T.parent, serial, names),
        child_frame_id=_foxglove_frame(T.child, serial, names),
        translation=pose.position,
        rotation=pose.orientation,
    )
    return bytes(msg.SerializeToString())


def camera_calibration_message(cal: CalibrationSet, time_ns: int) -> bytes:
    """The intrinsics as ``foxglove.CameraCalibration`` (R = I, P = [K | 0])."""
    K = cal.K
    P = [*K[0], 0.0, *K[1], 0.0, *K[2], 0.0]
    w, h = cal.image_size_px
    msg = CameraCalibration(
        timestamp=_stamp(time_ns),
        frame_id=_foxglove_frame("cam", cal.camera_serial, cal.tf_frames),
        width=w,
        height=h,
        distortion_model=cal.model.value,
        D=[float(v) for v in cal.distortion],
        K=[float(v) for v in K.reshape(-1)],
        R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        P=[float(v) for v in P],
    )
    return bytes(msg.SerializeToString())


def _color(p: Palette) -> Color:
    r, g, b = p.value.rgb
    return Color(r=r, g=g, b=b, a=1.0)


def image_annotations_message(
    record: PickRecord, reprojected_uv_px: list[tuple[float, float]]
) -> bytes:
    """Detected keypoints and, where model points are known, their reprojection under the
    recorded pose and intrinsics, in pixels; coloured by :mod:`monitor.picklog.palette`."""
    stamp = _stamp(record.time_ns)
    groups = [
        PointsAnnotation(
            timestamp=stamp,
            type=PointsAnnotation.POINTS,
            points=[Point2(x=u, y=v) for u, v in record.uv_px],
            outline_color=_color(Palette.KEYPOINT),
            thickness=4.0,
        )
    ]
    if reprojected_uv_px:
        groups.append(
            PointsAnnotation(
                timestamp=stamp,
                type=PointsAnnotation.POINTS,
                points=[Point2(x=u, y=v) for u, v in reprojected_uv_px],
                outline_color=_color(Palette.MODEL_POINT),
                thickness=2.0,
            )
        )
    return bytes(ImageAnnotations(points=groups).SerializeToString())


def image_message(
    data: bytes, fmt: str, time_ns: int, serial: str, names: Mapping[str, str] | None = None
) -> bytes:
    """An encoded frame as ``foxglove.CompressedImage`` (``fmt`` is ``png`` or ``jpeg``) in the
    camera's frame (``names["cam"]`` where configured)."""
    msg = CompressedImage(
        timestamp=_stamp(time_ns),
        frame_id=_foxglove_frame("cam", serial, names),
        data=data,
        format=fmt,
    )
    return bytes(msg.SerializeToString())
