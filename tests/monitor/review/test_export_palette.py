"""``review export``'s overlay and the MCAP file's ImageAnnotations draw in one palette, and the
exported overlay carries a legend naming every colour (pixel colours read back)."""

from __future__ import annotations

import numpy as np
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations

from monitor.picklog.messages import pick_messages, resolve_pick
from monitor.picklog.palette import LEGEND, Palette, bgr
from monitor.picklog.record import PickRecord
from monitor.picklog.schemas import Topics
from monitor.review.export import LEGEND_ROW_PX, draw_overlay, project
from tests.monitor.picklog import synth


def logged(seed: int = 3) -> tuple[PickRecord, ImageAnnotations, np.ndarray]:
    rng = np.random.default_rng(seed)
    cal = synth.calibration()
    pick = synth.pick(1, rng)
    msgs = dict(pick_messages(resolve_pick(pick, cal), None))
    record = PickRecord.model_validate_json(msgs[Topics.RECORD])
    ann = ImageAnnotations.FromString(msgs[Topics.annotations(pick.camera_serial)])
    assert pick.frame is not None
    return record, ann, pick.frame


def close(pixel: np.ndarray, p: Palette, tol: int = 40) -> bool:
    return int(np.abs(pixel.astype(int) - bgr(p)).sum()) <= tol


def test_mcap_annotations_use_the_palette() -> None:
    _, ann, _ = logged()
    keypoints, reprojected = ann.points
    for group, p in ((keypoints, Palette.KEYPOINT), (reprojected, Palette.MODEL_POINT)):
        c = group.outline_color
        assert (c.r, c.g, c.b) == p.value.rgb


def test_overlay_pixels_have_the_annotation_colours() -> None:
    record, ann, frame = logged()
    cal = synth.calibration()
    img = draw_overlay(frame, record, cal)
    h, w = frame.shape[:2]
    assert img.shape[1] == w and img.shape[0] > h
    for pt in ann.points[0].points:  # detected keypoints: the keypoint colour, as in Foxglove
        assert tuple(img[round(pt.y), round(pt.x)]) == bgr(Palette.KEYPOINT)
    assert record.P_obj is not None
    for u, v in project(np.array(record.P_obj), record, cal):  # rings of radius 7 around them
        ring = [
            img[round(v + 7 * np.sin(a)), round(u + 7 * np.cos(a))]
            for a in np.linspace(0, 2 * np.pi, 24, endpoint=False)
            if 0 <= round(v + 7 * np.sin(a)) < h and 0 <= round(u + 7 * np.cos(a)) < w
        ]
        assert sum(close(px, Palette.MODEL_POINT, 90) for px in ring) >= len(ring) // 3


def test_overlay_has_a_legend_below_the_frame() -> None:
    record, _, frame = logged()
    img = draw_overlay(frame, record, synth.calibration())
    h = frame.shape[0]
    top = img[:h].astype(int)
    grey = (top[..., 0] == top[..., 1]) & (top[..., 1] == top[..., 2])
    assert grey.mean() > 0.9  # the legend covers no part of the frame: it is drawn below it
    np.testing.assert_array_equal(top[..., 0][grey], frame[grey])
    strip = img[h:]
    assert strip.shape[0] >= len(LEGEND) * LEGEND_ROW_PX
    for k, p in enumerate(LEGEND):
        row = strip[k * LEGEND_ROW_PX : (k + 1) * LEGEND_ROW_PX + LEGEND_ROW_PX // 2]
        swatch, label = row[:, :32], row[:, 34:]
        assert any(close(px, p, 90) for px in swatch.reshape(-1, 3)), p
        assert (label.min(axis=2) > 200).sum() > 20, f"no label text for {p}"
