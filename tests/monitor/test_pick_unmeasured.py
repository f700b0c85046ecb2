"""The pick log's ROS-facing side: an imported, unmeasured hand-eye is flagged (the calibration
set carries the import record; every pick file's calibration metadata and attachment say so),
and the ``/tf`` and pose messages name the robot frames by the cell's TF names when configured
(``[registry] tf_base_frame`` / ``tf_flange_frame``; the camera stays ``cam-<serial>``)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from prometheus_client import CollectorRegistry

from monitor.check.calibration import load_snapshot
from monitor.check.capture import open_camera
from monitor.config import CameraConfig, PickLogSettings
from monitor.daemon.pick_service import PickLogService, pick_calibration
from monitor.picklog.calibration import PickCalibration
from monitor.picklog.record import Pick
from monitor.picklog.schemas import Topics
from monitor.sim.scenarios import register_truth
from registry.artefacts import ArtefactKind, Lineage, StreamKey
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.mount import Setup
from registry.io.easy_handeye import write_easy_handeye
from registry.io.foreign import ForeignOptions, import_foreign
from registry.io.formats import FileFormat
from registry.io.ros_frames import TfNames
from registry.store import Registry
from tests.monitor.cellkit import camera_config, migrated_sqlite


def calibration_set(reg: Registry, serial: str, lens: str) -> PickCalibration | None:
    """The pick log's calibration of ``serial`` + ``lens`` as the daemon builds it: from the one
    snapshot its checks load."""
    return pick_calibration(load_snapshot(reg, serial, lens, 0))


def refresh(svc: PickLogService, reg: Registry, cfg: CameraConfig) -> None:
    """What the daemon's refresh does for the pick log: load the camera's snapshot, hand it over."""
    svc.update([load_snapshot(reg, cfg.serial, cfg.lens, 0)])


def _decoded(path: Path, topic: str) -> list[Any]:
    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        return [m for _, _, _, m in reader.iter_decoded_messages(topics=[topic])]


def test_pick_files_flag_an_unmeasured_hand_eye(tmp_path: Path) -> None:
    url = migrated_sqlite(tmp_path / "u.db")
    cfg = camera_config()
    cam = open_camera(cfg.source, time.time_ns, serial=cfg.serial, fiducial=cfg.fiducial)
    assert cam.cell is not None
    with Registry.open(url) as reg:
        register_truth(reg, cam.cell, cfg.lens)
        cal = calibration_set(reg, cfg.serial, cfg.lens)
        assert cal is not None and cal.extra == {}  # measured: no flag
        X = cam.cell.rig.X
        setup = Setup.EYE_IN_HAND if X.parent == "flange" else Setup.EYE_TO_HAND
        text = write_easy_handeye(setup, X, TfNames(cam="cam_optical"), "sim")
        key = StreamKey(kind=ArtefactKind.HAND_EYE, camera=cfg.serial, lens=cfg.lens)
        opts = ForeignOptions(robot="sim", cell="sim", lineage=Lineage(intrinsics_version=1))
        reg.register(import_foreign(text, "sim.calib", FileFormat.EASY_HANDEYE, key, opts))
        cal = calibration_set(reg, cfg.serial, cfg.lens)
        assert cal is not None
        assert (
            "imported from easy_handeye2 (sim.calib), unmeasured"
            in cal.extra["unmeasured.hand-eye"]
        )
        svc = PickLogService(
            PickLogSettings(max_frame_wait_s=None),
            tmp_path / "p",
            [cfg],
            reg,
            CollectorRegistry(),
            tf_frames=TfNames(base="base_link", flange="tool0").robot_frames(),
        )
        refresh(svc, reg, cfg)
        T = FramedTransform("cam", "obj", T_from_R_t(np.eye(3), np.array([0.0, 0.0, 0.5])))
        svc.log(Pick("p-1", 1_760_000_000_000_000_000, cfg.serial, T))
        svc.close()
    (path,) = sorted((tmp_path / "p").glob("*.mcap"))
    with path.open("rb") as stream:
        reader = make_reader(stream)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        attached = {a.name: a.data for a in reader.iter_attachments()}
    tf = [(m.parent_frame_id, m.child_frame_id) for m in _decoded(path, Topics.TF)]
    poses = [m.frame_id for m in _decoded(path, Topics.T_BASE_OBJ)]
    assert "cam=cam_optical" in meta[f"calibration/{cfg.serial}"]["unmeasured.hand-eye"]
    record = json.loads(attached[f"calibration/{cfg.serial}.json"])
    assert "unmeasured.hand-eye" in record["extra"]
    assert record["tf_frames"] == {"base": "base_link", "flange": "tool0"}
    cam_id = f"cam-{cfg.serial}"
    assert tf[0] == (
        ("base_link", cam_id) if setup is Setup.EYE_TO_HAND else ("base_link", "tool0")
    )
    assert (cam_id, "obj") in tf and poses == ["base_link"]
