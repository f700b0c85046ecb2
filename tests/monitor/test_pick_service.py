"""The daemon's pick-log service in-process on a real SQLite registry and the virtual cell:
calibration sets from the registry, a calibration change starting a new file, the [picklog]
settings' refusals, and the daemon's start-up refusal of an unwritable directory."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from prometheus_client import CollectorRegistry

from monitor.check.calibration import load_snapshot
from monitor.check.capture import open_camera
from monitor.config import CameraConfig, PickLogSettings, load_section
from monitor.daemon.pick_api import PickPost, decode_frame, pick_from_post
from monitor.daemon.pick_service import (
    PickLogService,
    PickLogUnavailable,
    pick_calibration,
    pick_directory,
)
from monitor.picklog.calibration import PickCalibration
from monitor.picklog.errors import InvalidPick
from monitor.picklog.reader import read_picks
from monitor.picklog.record import Pick
from monitor.sim.scenarios import register_truth
from registry.artefacts import Artefact, ArtefactKind, GraspPayload, GraspResiduals, StreamKey
from registry.core.distortion import DistortionModel
from registry.core.frames import FramedTransform, T_from_R_t
from registry.errors import InvalidInput
from registry.settings import RegistrySettings
from registry.store import Registry
from tests.cli.helpers import calwatch
from tests.monitor.cellkit import camera_config, migrated_sqlite
from tests.monitor.daemonkit import commissioned_db, free_port, write_config


def calibration_set(reg: Registry, serial: str, lens: str) -> PickCalibration | None:
    """The pick log's calibration of ``serial`` + ``lens`` as the daemon builds it: from the one
    snapshot its checks load."""
    return pick_calibration(load_snapshot(reg, serial, lens, 0))


def refresh(svc: PickLogService, reg: Registry, cfg: CameraConfig) -> None:
    """What the daemon's refresh does for the pick log: load the camera's snapshot, hand it over."""
    svc.update([load_snapshot(reg, cfg.serial, cfg.lens, 0)])


T_NS = 1_760_000_000_000_000_000  # a capture time (Oct 2025), ns


def pick(i: int, serial: str = "SIM-DEMO") -> Pick:
    T = FramedTransform("cam", "obj", T_from_R_t(np.eye(3), np.array([0.0, 0.01 * i, 0.5])))
    return Pick(f"p-{i}", 1_760_000_000_000_000_000 + i, serial, T)


def test_calibration_change_starts_a_new_file(tmp_path: Path) -> None:
    url = migrated_sqlite(tmp_path / "c.db")
    cfg = camera_config()
    cam = open_camera(cfg.source, time.time_ns, serial=cfg.serial, fiducial=cfg.fiducial)
    assert cam.cell is not None
    with Registry.open(url) as reg:
        settings = PickLogSettings(max_frame_wait_s=None)
        svc = PickLogService(settings, tmp_path / "picks", [cfg], reg, CollectorRegistry())
        assert calibration_set(reg, cfg.serial, cfg.lens) is None
        refresh(svc, reg, cfg)  # nothing registered yet: no logger
        with pytest.raises(PickLogUnavailable, match="no configured camera"):
            svc.log(pick(0))
        assert svc.health()["writing"] is False and svc.health()["ok"]  # no fault: uncalibrated
        register_truth(reg, cam.cell, cfg.lens)
        cal = calibration_set(reg, cfg.serial, cfg.lens)
        assert cal is not None and cal.versions == {"intrinsics": 1, "hand-eye": 1}
        assert np.allclose(cal.hand_eye.matrix, cam.cell.rig.X.matrix)
        assert np.allclose(cal.camera.K, cam.cell.camera.intrinsics.K)
        assert cal.camera.model is DistortionModel.RADTAN5 and cal.lens == cfg.lens
        refresh(svc, reg, cfg)
        svc.log(pick(1))
        with pytest.raises(InvalidPick, match="no calibration set for camera 'OTHER'"):
            svc.log(pick(2, "OTHER"))
        refresh(svc, reg, cfg)  # unchanged: same file
        register_truth(reg, cam.cell, cfg.lens)  # a recalibration: v2 of both
        refresh(svc, reg, cfg)
        svc.log(pick(3))
        h = svc.health()
        assert h["writing"] and h["cameras"] == ["SIM-DEMO"]
        svc.close()
        svc.close()  # idempotent
    files = sorted((tmp_path / "picks").glob("*.mcap"))
    assert len(files) == 2, files
    got = [
        [(p.record.pick_id, p.record.calibration_versions) for p in read_picks(f)] for f in files
    ]
    assert got == [
        [("p-1", {"intrinsics": 1, "hand-eye": 1})],
        [("p-3", {"intrinsics": 2, "hand-eye": 2})],
    ]


def _grasp(serial: str, lens: str, part: str, z: float, gripper: str | None = None) -> Artefact:
    T = FramedTransform.from_R_t("obj", "grasp", np.eye(3), [0.0, 0.0, z])
    return Artefact(
        key=StreamKey(
            kind=ArtefactKind.GRASP, camera=serial, lens=lens, part=part, gripper=gripper
        ),
        payload=GraspPayload(transform=T, part=part, gripper=gripper),
        residuals=GraspResiduals(source="touch-test", error_mm=0.5, trials=10),
    )


def test_each_part_is_logged_through_its_registered_grasp_offset(tmp_path: Path) -> None:
    """The daemon's calibration set carries the active grasp offset of every part; a pick
    posted with ``part`` is logged through its offset and version, and a new grasp version
    starts a new file like any recalibration."""
    url = migrated_sqlite(tmp_path / "g.db")
    cfg = camera_config()
    cam = open_camera(cfg.source, time.time_ns, serial=cfg.serial, fiducial=cfg.fiducial)
    assert cam.cell is not None
    T_co = T_from_R_t(np.eye(3), np.array([0.01, 0.02, 0.5])).reshape(-1).tolist()

    def post(i: int, part: str) -> Pick:
        body = {"pick_id": f"g-{i}", "time_ns": T_NS + i, "camera": cfg.serial, "T_cam_obj": T_co}
        return pick_from_post(PickPost.model_validate({**body, "part": part}), None)

    with Registry.open(url) as reg:
        register_truth(reg, cam.cell, cfg.lens)
        reg.register(_grasp(cfg.serial, cfg.lens, "bracket-a", 0.03))
        reg.register(_grasp(cfg.serial, cfg.lens, "housing", 0.08, gripper="vacuum"))
        reg.register(_grasp(cfg.serial, "other-lens", "bracket-a", 0.5))  # not this lens
        cal = calibration_set(reg, cfg.serial, cfg.lens)
        assert cal is not None
        assert {(g.part, g.gripper, g.version) for g in cal.grasps} == {
            ("bracket-a", None, 1),
            ("housing", "vacuum", 1),
        }
        svc = PickLogService(
            PickLogSettings(max_frame_wait_s=None), tmp_path / "p", [cfg], reg, CollectorRegistry()
        )
        refresh(svc, reg, cfg)
        svc.log(post(1, "bracket-a"))
        reg.register(_grasp(cfg.serial, cfg.lens, "bracket-a", 0.035))  # a new offset: v2
        refresh(svc, reg, cfg)
        svc.log(post(2, "bracket-a"))
        svc.close()
    files = sorted((tmp_path / "p").glob("*.mcap"))
    assert len(files) == 2, files
    (first,), (second,) = (list(read_picks(f)) for f in files)
    for stored, z, version in ((first, 0.03, 1), (second, 0.035, 2)):
        rec = stored.record
        assert rec.part == "bracket-a"
        assert rec.calibration_versions == {"intrinsics": 1, "hand-eye": 1, "grasp": version}
        assert rec.T_base_grasp is not None
        expected = (
            cam.cell.rig.X.matrix
            @ np.array(T_co).reshape(4, 4)
            @ T_from_R_t(np.eye(3), np.array([0.0, 0.0, z]))
        )
        assert np.allclose(rec.T_base_grasp.matrix, expected, atol=1e-12)


def test_directory_defaults_to_data_dir(tmp_path: Path) -> None:
    s, none, d = PickLogSettings(), RegistrySettings(), RegistrySettings(data_dir=tmp_path / "d")
    assert pick_directory(s, none, {"CALWATCH_DATA_DIR": str(tmp_path)}) == tmp_path / "picks"
    assert pick_directory(s, d, {}) == tmp_path / "d" / "picks"
    assert pick_directory(s, none, {"XDG_DATA_HOME": "/x"}) == Path("/x/calwatch/picks")
    explicit = PickLogSettings(directory=tmp_path / "mine")
    assert pick_directory(explicit, none, {"CALWATCH_DATA_DIR": "/y"}) == tmp_path / "mine"


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        ("max_frame_wait_s = 0.6\nfsync_interval_s = 0.5", "must be below fsync_interval_s"),
        ('frame_format = "gif"', "frame_format"),
        ("jpeg_quality = 0", "jpeg_quality"),
        ("colour = 1", "colour"),
        ("max_queued_picks = 0", "max_queued_picks"),
    ],
)
def test_bad_picklog_settings_are_refused(tmp_path: Path, body: str, expected: str) -> None:
    path = tmp_path / "c.toml"
    path.write_text(f"[picklog]\n{body}\n")
    with pytest.raises(InvalidInput, match=expected) as info:
        load_section(PickLogSettings, path)
    assert "[picklog]" in str(info.value) and "\n" not in str(info.value)


def test_daemon_refuses_an_unwritable_pick_directory(tmp_path: Path) -> None:
    url, cfg = commissioned_db(tmp_path)
    path = write_config(tmp_path, url, cfg, free_port())
    (tmp_path / "picks").write_text("a file, not a directory")
    r = calwatch("--config", str(path), "daemon")
    assert r.code == 1, r.err
    assert r.err.startswith("calwatch: error: cannot write the pick log at "), r.err
    assert r.err.count("\n") == 1, r.err


def test_eye_in_hand_pick_from_http_form(tmp_path: Path) -> None:
    """An eye-in-hand pick as POST /v1/picks parses it: without T_base_flange it is refused;
    with it, T_base_obj = T_base_flange @ X @ T_cam_obj (X the registered truth)."""
    url = migrated_sqlite(tmp_path / "e.db")
    cfg = camera_config(source="sim:demo-eye-in-hand")
    cam = open_camera(cfg.source, time.time_ns, serial=cfg.serial, fiducial=cfg.fiducial)
    assert cam.cell is not None
    X = cam.cell.rig.X
    assert X.parent == "flange"
    T_bf = cam.cell.check_pose
    frame = cam.cell.render(time.time_ns())
    jpeg = cv2.imencode(".jpg", cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))[1].tobytes()
    T_co = T_from_R_t(np.eye(3), np.array([0.01, 0.02, 0.4])).reshape(-1).tolist()
    base = {"pick_id": "eih-1", "time_ns": T_NS, "camera": cfg.serial, "T_cam_obj": T_co}
    with Registry.open(url) as reg:
        register_truth(reg, cam.cell, cfg.lens)
        svc = PickLogService(
            PickLogSettings(max_frame_wait_s=None), tmp_path / "p", [cfg], reg, CollectorRegistry()
        )
        refresh(svc, reg, cfg)
        with pytest.raises(InvalidPick, match="eye-in-hand: the pick needs T_base_flange"):
            svc.log(pick_from_post(PickPost.model_validate(base), decode_frame(jpeg)))
        post = PickPost.model_validate({**base, "T_base_flange": T_bf.matrix.reshape(-1).tolist()})
        decoded = decode_frame(jpeg)
        assert decoded.shape == (*frame.shape, 3)
        svc.log(pick_from_post(post, decoded))
        svc.close()
    (stored,) = [p for f in (tmp_path / "p").glob("*.mcap") for p in read_picks(f)]
    rec = stored.record
    expected = T_bf @ X @ FramedTransform("cam", "obj", np.array(T_co).reshape(4, 4))
    assert np.allclose(rec.T_base_obj.matrix, expected.matrix, atol=1e-12)
    assert rec.T_base_flange is not None and rec.frame.encoding == "png"
    assert (rec.frame.width_px, rec.frame.height_px) == (frame.shape[1], frame.shape[0])


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (b"", "empty part"),
        (b"GIF89a....", "not a PNG or JPEG"),
        (cv2.imencode(".png", np.zeros((4, 4, 4), np.uint8))[1].tobytes(), "4 channels"),
    ],
)
def test_undecodable_frames_are_refused(data: bytes, expected: str) -> None:
    with pytest.raises(ValueError, match=expected):
        decode_frame(data)


def test_a_pick_right_after_an_activation_is_logged_with_the_new_calibration(
    tmp_path: Path,
) -> None:
    """No refresh in between (the daemon's runs every watchdog interval, ~10 s): the pick logged
    right after a new hand-eye is registered and activated, and right after the rollback, is
    logged with the calibration active then (versions and ``T_base_cam``), each in a new file."""
    url = migrated_sqlite(tmp_path / "a.db")
    cfg = camera_config()
    cam = open_camera(cfg.source, time.time_ns, serial=cfg.serial, fiducial=cfg.fiducial)
    assert cam.cell is not None
    he_key = StreamKey(kind=ArtefactKind.HAND_EYE, camera=cfg.serial, lens=cfg.lens)
    with Registry.open(url) as reg:
        register_truth(reg, cam.cell, cfg.lens)
        X1 = cam.cell.rig.X
        X2 = X1 @ FramedTransform.from_R_t(X1.child, X1.child, np.eye(3), [0.005, 0.0, 0.0])
        v1 = reg.get(he_key).artefact
        payload = v1.payload.model_copy(update={"transform": X2})
        svc = PickLogService(
            PickLogSettings(max_frame_wait_s=None), tmp_path / "p", [cfg], reg, CollectorRegistry()
        )
        refresh(svc, reg, cfg)  # the daemon's start-up load
        svc.log(pick(1))
        reg.register(v1.model_copy(update={"payload": payload}), reason="recalibrated")
        svc.log(pick(2))
        reg.rollback(he_key, reason="the new X misses")
        svc.log(pick(3))
        svc.close()
    files = sorted((tmp_path / "p").glob("*.mcap"))
    got = {p.record.pick_id: p.record for f in files for p in read_picks(f)}
    assert {i: r.calibration_versions["hand-eye"] for i, r in got.items()} == {
        "p-1": 1,
        "p-2": 2,
        "p-3": 1,
    }
    assert len(files) == 3, files  # each change starts a new file that records its set
    for pid, X in (("p-1", X1), ("p-2", X2), ("p-3", X1)):
        assert np.allclose(got[pid].T_base_cam.matrix, X.matrix, atol=1e-12), pid


def test_a_database_outage_neither_blocks_nor_loses_picks(tmp_path: Path) -> None:
    """The registry unreachable (its SQLite file gone): picks are logged at once with the
    calibration loaded before, counted as unchecked; once it answers again they follow it."""
    url = migrated_sqlite(tmp_path / "o.db")
    cfg = camera_config()
    cam = open_camera(cfg.source, time.time_ns, serial=cfg.serial, fiducial=cfg.fiducial)
    assert cam.cell is not None
    metrics = CollectorRegistry()
    with Registry.open(url) as reg:
        register_truth(reg, cam.cell, cfg.lens)
        svc = PickLogService(
            PickLogSettings(max_frame_wait_s=None), tmp_path / "p", [cfg], reg, metrics
        )
        svc.log(pick(1))  # the first pick loads the calibration: no refresh needed
        db, aside = tmp_path / "o.db", tmp_path / "aside.db"
        reg.engine.dispose()
        db.rename(aside)
        db.mkdir()  # the path now cannot be opened as a database: unreachable
        t = time.perf_counter()
        for i in (2, 3, 4):
            svc.log(pick(i))
        assert time.perf_counter() - t < 0.5
        unchecked = metrics.get_sample_value("calwatch_pick_calibration_unchecked_total")
        assert unchecked == 3
        db.rmdir()
        aside.rename(db)
        register_truth(reg, cam.cell, cfg.lens)  # v2 of both
        svc.follow(force=True)  # the watchdog's refresh (or a pick after RETRY_S)
        svc.log(pick(5))
        svc.close()
    files = sorted((tmp_path / "p").glob("*.mcap"))
    got = [(p.record.pick_id, p.record.calibration_versions) for f in files for p in read_picks(f)]
    v1, v2 = {"intrinsics": 1, "hand-eye": 1}, {"intrinsics": 2, "hand-eye": 2}
    assert got == [("p-1", v1), ("p-2", v1), ("p-3", v1), ("p-4", v1), ("p-5", v2)]
