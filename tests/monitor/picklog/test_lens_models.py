"""Pick-log annotations and review overlays project through the camera's exact lens model.

Issue 13: the fisheye branch of both projections (``cv2.fisheye.projectPoints``) was handed the
pose translation as a strided view of the 4x4 matrix, which OpenCV's fisheye code refuses
(``isContinuous`` assertion): logging a pick with model points from a fisheye camera raised
``cv2.error``, and so did drawing its review overlay. What must hold: for a fisheye and a radtan8
camera, the annotation's reprojected points and the overlay's projection are the true
projection of the model points under the recorded pose.
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations

from monitor.picklog import PickCalibration, Topics
from monitor.picklog.messages import pick_messages, resolve_pick
from monitor.picklog.record import PickRecord
from monitor.review.export import project
from registry.core.camera import CameraModel
from registry.core.distortion import DistortionModel
from tests.monitor.picklog import synth

LENSES = {
    "fisheye": (np.array([0.041, -0.012, 0.0031, -0.0007]), DistortionModel.FISHEYE),
    "radtan8": (
        np.array([1.2, 0.35, 0.0006, -0.0004, 0.01, 1.45, 0.62, 0.05]),
        DistortionModel.RADTAN8,
    ),
}


def lens_calibration(name: str) -> PickCalibration:
    dist, model = LENSES[name]
    base = synth.calibration()
    return replace(base, camera=CameraModel(base.camera.K, dist, base.image_size_px, model))


def truth_px(cal: PickCalibration, record: PickRecord) -> np.ndarray:
    """OpenCV's projection, called here directly (independent of CameraModel)."""
    assert record.P_obj is not None
    P = np.array(record.P_obj, np.float64).reshape(-1, 1, 3)
    rvec = cv2.Rodrigues(record.T_cam_obj.R)[0]
    tvec = record.T_cam_obj.t.reshape(3, 1).copy()
    K, D = np.array(cal.camera.K), np.array(cal.camera.dist)
    if cal.camera.is_fisheye:
        uv, _ = cv2.fisheye.projectPoints(P, rvec, tvec, K, D)
    else:
        uv, _ = cv2.projectPoints(P, rvec, tvec, K, D)
    return np.asarray(uv).reshape(-1, 2)


@pytest.mark.parametrize("name", sorted(LENSES))
def test_annotations_and_overlay_reproject_through_the_lens_model(name: str) -> None:
    cal = lens_calibration(name)
    pick = synth.pick(1, np.random.default_rng(3), with_frame=False)
    msgs = dict(pick_messages(resolve_pick(pick, cal), None))
    record = PickRecord.model_validate_json(msgs[Topics.RECORD])
    truth = truth_px(cal, record)
    annotations = ImageAnnotations.FromString(msgs[Topics.annotations(cal.camera_serial)])
    reprojected = np.array([(p.x, p.y) for p in annotations.points[1].points])
    np.testing.assert_allclose(reprojected, truth, atol=1e-6)
    np.testing.assert_allclose(project(np.array(record.P_obj), record, cal), truth, atol=1e-6)
