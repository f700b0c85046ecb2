"""Verdict paths of one check, end to end on the virtual cell: frames rendered, real detection,
real registry (SQLite), row stored, metrics exported."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
from prometheus_client import CollectorRegistry

from monitor.check.capture import CameraHandle, open_camera
from monitor.check.checks import CheckRunner, torn_rows
from monitor.check.metrics import MonitorMetrics
from monitor.check.sources import ImageFilesSource
from monitor.check.store import Trigger, last_check, list_checks
from monitor.sim.cell import Fault, FaultKind, VirtualCamera
from registry.artefacts import ArtefactKind, HandEyePayload, StreamKey
from registry.core.drift import FailureReason, Verdict
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.rotations import R_from_rotvec
from tests.monitor.cellkit import Kit, make_kit


@pytest.fixture(scope="module")
def kit(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Kit]:
    k = make_kit(tmp_path_factory.mktemp("checks"))
    yield k
    k.registry.close()


def runner(kit: Kit, camera: CameraHandle | None = None) -> tuple[CheckRunner, CollectorRegistry]:
    reg = CollectorRegistry()
    metrics = MonitorMetrics(reg, version="t", opencv="5", python="3")
    metrics.configure_camera(kit.cfg.serial, interval_s=3600, thresholds=kit.cfg.thresholds())
    return CheckRunner(kit.cfg, camera or kit.camera, kit.registry, kit.clock, metrics), reg


def fresh_camera(kit: Kit) -> CameraHandle:
    return open_camera(kit.cfg.source, kit.clock, serial=kit.cfg.serial, fiducial=kit.cfg.fiducial)


def nudge(dx_m: float, rot_deg: float = 0.0) -> FramedTransform:
    R = R_from_rotvec(np.array([0.0, np.radians(rot_deg), 0.0]))
    return FramedTransform("cam", "camnew", T_from_R_t(R, np.array([dx_m, 0.0, 0.0])))


def test_commissioning_registers_reference_with_lineage(kit: Kit) -> None:
    assert kit.commissioned is not None
    v = kit.commissioned.result.version
    assert v.key.kind is ArtefactKind.FIDUCIAL_REFERENCE
    assert (v.artefact.lineage.intrinsics_version, v.artefact.lineage.hand_eye_version) == (1, 1)
    assert kit.commissioned.result.activated
    # The reference agrees with the cell's true fiducial pose (ground truth) to ~1 mm.
    assert kit.camera.cell is not None
    err_m, err_rad = kit.commissioned.measurement.T.distance_to(kit.camera.cell.T_base_fid)
    assert err_m < 3e-3 and err_rad < np.radians(0.5)


def test_no_drift_is_ok_stored_and_exported(kit: Kit) -> None:
    r, reg = runner(kit)
    kit.clock.advance(60)
    res = r.run(Trigger.MANUAL)
    assert res.record.verdict is Verdict.OK, res.outcome.detail
    stored = last_check(kit.registry.engine, kit.cfg.serial)
    assert stored is not None and stored.id == res.record.id
    assert (stored.intrinsics_version, stored.hand_eye_version, stored.reference_version) == (
        1,
        1,
        1,
    )
    assert stored.frames_used == 5 and stored.trigger is Trigger.MANUAL
    assert stored.translation_drift_m is not None and stored.translation_drift_m < 1e-3
    assert "T_base_fid" in stored.detail
    labels = {"camera": kit.cfg.serial, "result": "ok"}
    assert reg.get_sample_value("calwatch_checks_total", labels) == 1.0
    assert reg.get_sample_value(
        "calwatch_last_successful_check_timestamp_seconds", {"camera": kit.cfg.serial}
    ) == pytest.approx(stored.finished_ns / 1e9)


def test_nudge_raises_alarm(kit: Kit) -> None:
    cam = fresh_camera(kit)
    assert cam.cell is not None
    cam.cell.faults.append(Fault(FaultKind.NUDGE, kit.clock(), delta=nudge(0.004)))
    r, reg = runner(kit, cam)
    kit.clock.advance(60)
    res = r.run(Trigger.MANUAL)
    assert res.record.verdict is Verdict.ALARM, res.outcome.detail
    assert res.record.translation_drift_m == pytest.approx(0.004, rel=0.25)
    assert (
        reg.get_sample_value(
            "calwatch_check_verdict", {"camera": kit.cfg.serial, "verdict": "alarm"}
        )
        == 1.0
    )


@pytest.mark.parametrize(
    ("fault", "reason"),
    [
        (FaultKind.OCCLUDED_FIDUCIAL, FailureReason.FIDUCIAL_NOT_FOUND),
        (FaultKind.DISCONNECT, FailureReason.CAMERA_UNAVAILABLE),
        (FaultKind.CORRUPT_FRAME, FailureReason.CORRUPTED_FRAME),
    ],
)
def test_faults_fail_with_their_reason(kit: Kit, fault: FaultKind, reason: FailureReason) -> None:
    cam = fresh_camera(kit)
    assert cam.cell is not None
    cam.cell.faults.append(Fault(fault, kit.clock()))
    r, reg = runner(kit, cam)
    kit.clock.advance(60)
    res = r.run(Trigger.SCHEDULE, shift_ns=kit.clock())
    assert (res.record.verdict, res.record.reason) == (Verdict.FAILED, reason), res.outcome.detail
    assert res.record.id is not None
    assert (
        reg.get_sample_value(
            "calwatch_check_failures_total", {"camera": kit.cfg.serial, "reason": reason.value}
        )
        == 1.0
    )


def test_frame_size_mismatch_fails(kit: Kit, tmp_path: Path) -> None:
    assert kit.camera.cell is not None
    for i in range(kit.cfg.frames_per_check):  # distinct exposures (one repeated is frozen)
        img = kit.camera.cell.render(kit.clock())
        cv2.imwrite(str(tmp_path / f"f{i}.png"), cv2.resize(img, (320, 240)))
    cam = CameraHandle(ImageFilesSource(str(tmp_path / "*.png"), kit.clock))
    r, _ = runner(kit, cam)
    res = r.run(Trigger.MANUAL)
    assert (res.record.verdict, res.record.reason) == (
        Verdict.FAILED,
        FailureReason.FRAME_SIZE_MISMATCH,
    ), res.outcome.detail


def test_history_lists_newest_first(kit: Kit) -> None:
    rows = list_checks(kit.registry.engine, kit.cfg.serial)
    assert len(rows) >= 2
    assert [r.finished_ns for r in rows] == sorted((r.finished_ns for r in rows), reverse=True)


def test_hand_eye_registered_after_commissioning_is_uncommissioned(tmp_path: Path) -> None:
    k = make_kit(tmp_path)
    try:
        # A recalibration that moved X by 5 mm: compared with the old reference it would read as
        # a 5 mm drift alarm. It must be "uncommissioned" instead.
        key = StreamKey(kind=ArtefactKind.HAND_EYE, camera=k.cfg.serial, lens=k.cfg.lens)
        old = k.registry.active(key)
        assert old is not None and isinstance(old.artefact.payload, HandEyePayload)
        X = old.artefact.payload.transform
        moved = FramedTransform(X.parent, X.child, X.matrix @ nudge(0.005).matrix)
        art = old.artefact.model_copy(
            update={"payload": old.artefact.payload.model_copy(update={"transform": moved})}
        )
        k.registry.register(art, reason="recalibrated")
        r, reg = runner(k)
        res = r.run(Trigger.MANUAL)
        assert res.record.verdict is Verdict.UNCOMMISSIONED, res.outcome.detail
        assert res.record.hand_eye_version == 2 and res.record.reference_version == 1
        assert "re-commission" in res.outcome.detail
        assert (
            reg.get_sample_value(
                "calwatch_check_verdict", {"camera": k.cfg.serial, "verdict": "alarm"}
            )
            == 0.0
        )
    finally:
        k.registry.close()


def test_eye_in_hand_without_robot_pose_fails(tmp_path: Path) -> None:
    k = make_kit(tmp_path, source="sim:demo-eye-in-hand")
    try:
        assert k.commissioned is not None and k.commissioned.result.version.artefact.payload
        assert k.camera.cell is not None
        no_robot = CameraHandle(VirtualCamera(k.camera.cell))  # no robot source, no config pose
        r, _ = runner(k, no_robot)
        res = r.run(Trigger.MANUAL)
        assert (res.record.verdict, res.record.reason) == (
            Verdict.FAILED,
            FailureReason.NO_ROBOT_POSE,
        ), res.outcome.detail
        # With the robot's pose the same check measures and is ok.
        r2, _ = runner(k)
        assert r2.run(Trigger.MANUAL).record.verdict is Verdict.OK
        # So does one with the check pose from the configuration (4x4 row-major, in mm).
        M = k.camera.cell.check_pose.matrix.copy()
        M[:3, 3] *= 1000.0
        cfg = k.cfg.model_copy(
            update={
                "check_pose": tuple(float(x) for x in M.reshape(-1)),
                "check_pose_format": "matrix",
                "check_pose_units": "mm",
            }
        )
        r3 = CheckRunner(cfg, no_robot, k.registry, k.clock)
        assert r3.run(Trigger.MANUAL).record.verdict is Verdict.OK
    finally:
        k.registry.close()


def test_uncommissioned_camera(tmp_path: Path) -> None:
    k = make_kit(tmp_path, commissioned=False)
    try:
        res = runner(k)[0].run(Trigger.MANUAL)
        assert res.record.verdict is Verdict.UNCOMMISSIONED
        assert "calwatch monitor commission" in res.outcome.detail
    finally:
        k.registry.close()


def test_torn_frame_detection_is_not_fooled_by_a_dark_frame() -> None:
    rng = np.random.default_rng(0)
    dark = rng.poisson(0.5, (100, 80)).astype(np.uint8)  # read noise: no row all zero
    assert torn_rows(dark) == 0
    torn = dark.copy()
    torn[70:] = 0
    assert torn_rows(torn) == 30
    tiny_tail = dark.copy()
    tiny_tail[98:] = 0  # 2 % of the height: not a torn buffer
    assert torn_rows(tiny_tail) == 0
