"""One camera model end to end on the virtual cell (issue 13): a fisheye and a radtan8 camera.

The intrinsics the daemon loads once per camera (``load_snapshot``) carry the exact distortion
model; the fiducial check, the pick log's annotation of a pick and the review's replay of it all
go through that one :class:`~registry.core.camera.CameraModel`. Truth is the cell's: where it put
the fiducial and the parts, and where their keypoints land in its (noise-free) image.

Tolerances: the fiducial check as in ``test_check_lens_models`` (8 mm, 1 deg, 0.15 px RMS: a
single marker's sub-pixel corners); the annotation's reprojection of the true pose 1e-6 px (the
same lens model, rounding only); the replay's re-solved pose from noise-free keypoints 0.01 mm
and 1e-4 rad, 1e-3 px RMS (a few keypoints on a small part: measured 2e-7 m, 1e-6 rad). A fisheye
read as radtan fails it (checked by dropping the model in ``camera_model_from_payload``: the
fiducial is then measured 105 mm and 30 deg off).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations

from monitor.check.calibration import load_snapshot
from monitor.check.commission import commission
from monitor.daemon.pick_service import pick_calibration
from monitor.picklog.messages import pick_messages, resolve_pick
from monitor.picklog.record import Pick, PickRecord
from monitor.picklog.schemas import Topics
from monitor.review.export import project
from monitor.review.replay import replay_pick
from registry.core.camera import CameraModel
from registry.core.distortion import DistortionModel
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.rotations import R_from_rotvec
from tests.monitor.cellkit import camera_config
from tests.monitor.test_check_lens_models import (
    FISHEYE,
    RATIONAL,
    RMS_PX,
    TRUTH_DEG,
    TRUTH_MM,
    off_axis_cell,
)

ANNOTATION_PX = 1e-6
REPLAY_M = 1e-5
REPLAY_RAD = 1e-4
REPLAY_RMS_PX = 1e-3


@pytest.mark.parametrize(
    ("lens", "model", "angle_deg"),
    [(FISHEYE, DistortionModel.FISHEYE, 30.0), (RATIONAL, DistortionModel.RADTAN8, 25.0)],
    ids=["fisheye", "radtan8"],
)
def test_check_annotation_and_replay_get_the_truth(
    tmp_path: Path, lens: CameraModel, model: DistortionModel, angle_deg: float
) -> None:
    k = off_axis_cell(tmp_path, lens, angle_deg)
    cfg = camera_config()
    try:
        snap = load_snapshot(k.registry, cfg.serial, cfg.lens, k.clock())
        assert snap.intrinsics is not None and snap.intrinsics.model is model

        # The fiducial check (commissioning measures through the same snapshot).
        done = commission(cfg, k.camera, k.registry, k.clock(), frames=4)
        err_m, err_rad = done.measurement.T.distance_to(k.cell.T_base_fid)
        assert err_m < TRUTH_MM / 1000 and np.degrees(err_rad) < TRUTH_DEG, (err_m, err_rad)
        assert done.measurement.rms_px < RMS_PX

        # The pick log's calibration comes from the same snapshot.
        cal = pick_calibration(snap)
        assert cal is not None and cal.camera is snap.intrinsics
        t = k.clock()
        for obj in k.cell.objects:
            T_cam_obj = k.cell.T_base_cam_at(t).inverse() @ obj.T_base_obj
            uv_true = k.cell.keypoints_px(obj, t)
            # The vision app recorded a pose 2 mm and 0.3 deg off; its keypoints are the truth.
            off = FramedTransform(
                "obj", "obj", T_from_R_t(R_from_rotvec([0.005, 0.0, 0.0]), [0.002, 0.0, 0.0])
            )
            pick = Pick(
                pick_id=f"{obj.name}-1",
                time_ns=t,
                camera_serial=cfg.serial,
                T_cam_obj=T_cam_obj,
                uv_px=uv_true,
                P_obj=obj.keypoints_obj,
            )
            msgs = dict(pick_messages(resolve_pick(pick, cal), None))
            record = PickRecord.model_validate_json(msgs[Topics.RECORD])
            notes = ImageAnnotations.FromString(msgs[Topics.annotations(cfg.serial)])
            reprojected = np.array([(p.x, p.y) for p in notes.points[1].points])
            np.testing.assert_allclose(reprojected, uv_true, atol=ANNOTATION_PX)
            overlay = project(np.asarray(obj.keypoints_obj), record, cal)
            np.testing.assert_allclose(overlay, uv_true, atol=ANNOTATION_PX)

            # Review replay: re-solve the recorded (wrong) pose from the keypoints.
            wrong = record.model_copy(update={"T_cam_obj": T_cam_obj @ off})
            r = replay_pick(wrong, intrinsics=snap.intrinsics)
            d_m, d_rad = r.T_cam_obj.distance_to(T_cam_obj)
            assert d_m < REPLAY_M and d_rad < REPLAY_RAD, (obj.name, d_m, d_rad)
            assert r.pnp_rms_px is not None and r.pnp_rms_px < REPLAY_RMS_PX
    finally:
        k.registry.close()
