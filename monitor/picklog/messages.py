"""What one pick writes: its poses through the calibration, and its messages in order.

:func:`resolve_pick` computes ``T_base_cam``, ``T_base_obj = T_base_cam @ T_cam_obj`` and
``T_base_grasp = T_base_obj @ T_obj_grasp`` in the caller's thread (so a pick that can never be
logged is refused at once); :func:`pick_messages` serializes the pick in the writer thread.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from monitor.picklog.calibration import CalibrationSet, RosDistortionModel
from monitor.picklog.encoder import EncodedFrame
from monitor.picklog.errors import InvalidPick
from monitor.picklog.record import FrameInfo, Pick, PickRecord
from monitor.picklog.schemas import (
    Topics,
    frame_transform_message,
    image_annotations_message,
    image_message,
    pose_in_frame_message,
)
from registry.core.frames import FramedTransform
from registry.errors import InvalidInput

__all__ = ["ResolvedPick", "pick_messages", "resolve_pick"]


@dataclass(frozen=True)
class ResolvedPick:
    """A pick with the calibration set it is logged through and the poses computed from it."""

    pick: Pick
    cal: CalibrationSet
    T_base_cam: FramedTransform
    T_base_obj: FramedTransform
    T_base_grasp: FramedTransform | None
    T_obj_grasp: FramedTransform | None = None  # the grasp offset used
    grasp_version: int | None = None  # its registry version (a registered per-part offset)

    @property
    def calibration_versions(self) -> dict[str, int]:
        """Artefact kind -> version this pick was logged through: ``grasp`` is its part's
        offset, the set's own for the default offset, absent when the pick used none."""
        out = dict(self.cal.versions)
        if self.grasp_version is not None:
            out["grasp"] = self.grasp_version
        elif self.T_obj_grasp is None:
            out.pop("grasp", None)
        return out


def resolve_pick(pick: Pick, cal: CalibrationSet) -> ResolvedPick:
    """Base-frame poses of ``pick`` through ``cal``; :class:`InvalidPick` when impossible."""
    try:
        T_base_cam = cal.T_base_cam(pick.T_base_flange)
    except InvalidInput as exc:
        raise InvalidPick(pick.pick_id, str(exc)) from exc
    T_base_obj = T_base_cam @ pick.T_cam_obj
    # The part's registered offset; the set's default for a pick naming no part, or when the
    # set has no per-part offsets at all; none for a part without one (never another part's).
    grasp = cal.grasp_for(pick.part, pick.gripper)
    T_obj_grasp = cal.T_obj_grasp if pick.part is None or not cal.grasps else None
    if grasp is not None:
        T_obj_grasp = grasp.T_obj_grasp
    T_base_grasp = None if T_obj_grasp is None else T_base_obj @ T_obj_grasp
    return ResolvedPick(
        pick,
        cal,
        T_base_cam,
        T_base_obj,
        T_base_grasp,
        T_obj_grasp,
        None if grasp is None else grasp.version,
    )


def pick_messages(
    item: ResolvedPick,
    encoded: EncodedFrame | None,
    *,
    frame_dropped: bool = False,
    frame_skipped: bool = False,
) -> list[tuple[str, bytes]]:
    """(topic, serialized message) of one pick, small ones first and the frame last; the record
    lists every topic written. ``encoded`` is ``None`` when the frame was dropped or absent;
    ``frame_dropped`` says the logger dropped it before it reached the writer, ``frame_skipped``
    that the frame policy did not keep it."""
    pick, cal = item.pick, item.cal
    serial = pick.camera_serial
    t = pick.time_ns
    topics = [Topics.RECORD, Topics.T_CAM_OBJ, Topics.T_BASE_OBJ]
    if item.T_base_grasp is not None:
        topics.append(Topics.T_BASE_GRASP)
    tfs = [item.T_base_cam, pick.T_cam_obj]
    if pick.T_base_flange is not None:
        tfs = [pick.T_base_flange, cal.hand_eye, pick.T_cam_obj]
    if item.T_obj_grasp is not None:
        tfs.append(item.T_obj_grasp)
    topics += [Topics.TF] * len(tfs) + [Topics.annotations(serial)]
    if encoded is not None:
        topics.append(Topics.image(serial))
        info = FrameInfo(
            encoding=encoded.fmt.value, width_px=encoded.width_px, height_px=encoded.height_px
        )
    else:
        info = FrameInfo(
            encoding=None,
            dropped=frame_dropped or pick.frame is not None,
            skipped=frame_skipped,
        )
    record = PickRecord(
        pick_id=pick.pick_id,
        time_ns=t,
        camera_serial=serial,
        outcome=pick.outcome,
        uv_px=[(float(u), float(v)) for u, v in pick.uv_px],
        P_obj=None if pick.P_obj is None else [tuple(map(float, p)) for p in pick.P_obj],
        inliers=pick.inliers,
        reprojection_rms_px=None
        if np.isnan(pick.reprojection_rms_px)
        else float(pick.reprojection_rms_px),
        T_cam_obj=pick.T_cam_obj,
        T_base_flange=pick.T_base_flange,
        T_base_cam=item.T_base_cam,
        T_base_obj=item.T_base_obj,
        T_base_grasp=item.T_base_grasp,
        part=pick.part,
        gripper=pick.gripper,
        calibration_versions=item.calibration_versions,
        frame=info,
        topics=topics,
        application=dict(pick.application),
    )
    msgs: list[tuple[str, bytes]] = [
        (Topics.RECORD, record.model_dump_json().encode()),
        (Topics.T_CAM_OBJ, pose_in_frame_message(pick.T_cam_obj, t, serial)),
        (Topics.T_BASE_OBJ, pose_in_frame_message(item.T_base_obj, t, serial, cal.tf_frames)),
    ]
    if item.T_base_grasp is not None:
        msgs.append(
            (
                Topics.T_BASE_GRASP,
                pose_in_frame_message(item.T_base_grasp, t, serial, cal.tf_frames),
            )
        )
    msgs += [(Topics.TF, frame_transform_message(T, t, serial, cal.tf_frames)) for T in tfs]
    msgs.append(
        (Topics.annotations(serial), image_annotations_message(record, _reproject(pick, cal)))
    )
    if encoded is not None:
        msgs.append(
            (
                Topics.image(serial),
                image_message(encoded.data, encoded.fmt.value, t, serial, cal.tf_frames),
            )
        )
    return msgs


def _reproject(pick: Pick, cal: CalibrationSet) -> list[tuple[float, float]]:
    """Model points projected under the recorded pose and intrinsics, pixels (N, 2)."""
    if pick.P_obj is None or len(pick.P_obj) == 0:
        return []
    rvec, _ = cv2.Rodrigues(pick.T_cam_obj.R)
    tvec = pick.T_cam_obj.t.reshape(3, 1).copy()  # cv2.fisheye refuses a strided view
    P = pick.P_obj.reshape(-1, 1, 3)
    if cal.model is RosDistortionModel.FISHEYE:
        uv, _ = cv2.fisheye.projectPoints(P, rvec, tvec, cal.K, cal.distortion)
    else:
        uv, _ = cv2.projectPoints(P, rvec, tvec, cal.K, cal.distortion)
    return [(float(u), float(v)) for u, v in uv.reshape(-1, 2)]
